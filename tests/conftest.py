import os

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")

# Property tests draw the same examples on every run (the project's rule: random instances are
# seeded); THESISLIB_HYPOTHESIS=explore draws new ones, to look for counterexamples by hand.
settings.register_profile("seeded", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile("explore" if os.environ.get("THESISLIB_HYPOTHESIS") == "explore" else "seeded")
