"""The `tl` command: `main` parses and dispatches, one module per group of commands
(`train`, `runs`, `static`), `common` what they share, `format` their text output."""
