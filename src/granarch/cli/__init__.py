"""CLI layer (top): the granarch command, a thin table of subcommands over the library."""
