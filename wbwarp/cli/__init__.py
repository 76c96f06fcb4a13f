"""Command-line interface: ``wbwarp <command>``; one module per command."""
