"""`python -m mmtrack.exercises SUBMISSION...`: the same as `mmtrack grade SUBMISSION...`."""
import sys

from mmtrack.cli import main

sys.exit(main(["grade", *sys.argv[1:]]))
