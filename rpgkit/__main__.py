"""``python -m rpgkit`` = the ``rpgkit`` command."""

from rpgkit.cli import app

app(prog_name="rpgkit")
