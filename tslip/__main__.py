"""``python -m tslip`` runs the command line."""

from .cli import run

run()
