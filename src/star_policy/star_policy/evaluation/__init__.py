"""Closed-loop evaluation of a policy in the simulator: episodes, the paper's SR and TCR, a JSON report."""
