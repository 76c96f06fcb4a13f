"""The one table of library fields and command-line options.

The library names a bad setting by its field (:class:`wbwarp.errors.FieldError`, ``cut_row``)
and mentions others with :func:`wbwarp.errors.ref`; the CLI says each with its option
(:func:`flag`, ``--cut-row``). A field's option is ``--`` + the field with ``-`` for ``_``
(of a nested setting, ``settings.box``, its last part), unless :data:`FLAGS` says otherwise.
"""

from __future__ import annotations

FLAGS: dict[str, str] = {
    "targets": "--target",
    "client": "--scheduler",
    "settings.particles": "--refine-particles",
    "settings.iters": "--refine-iters",
    "variants": "--fit",
}
"""Library field -> option, where the option is not the rule's (see the module docstring)."""


def flag(field: str) -> str:
    """The command-line option of a library field: ``cut_row`` -> ``--cut-row``."""
    return FLAGS.get(field, "--" + field.rpartition(".")[2].replace("_", "-"))
