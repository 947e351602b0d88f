"""``python -m tslip`` runs the command line."""

from .cli import app

app(prog_name="tslip")
