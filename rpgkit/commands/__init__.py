"""CLI command modules; each defines ``register(app: typer.Typer)`` and keeps no logic of its own."""
