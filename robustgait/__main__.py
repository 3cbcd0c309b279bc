"""``python -m robustgait`` runs the command line."""

from robustgait.cli import app

app(prog_name="robustgait")
