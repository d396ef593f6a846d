"""`python -m mmtrack.exercises FILE...`: grade submissions (see `mmtrack.exercises.grader`)."""
import sys

from mmtrack.exercises.grader import main

sys.exit(main())
