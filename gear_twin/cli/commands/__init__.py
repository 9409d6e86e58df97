"""Sub-commands of ``gear-twin``: one module each with HELP, add_arguments(p), run(args)."""
