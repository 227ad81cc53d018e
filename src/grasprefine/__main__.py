"""``python -m grasprefine`` runs the command-line interface."""

from grasprefine.cli import main

main()
