"""Learning and acting: the VTLA model (cached-prefix 10-step Euler flow inference), training, evaluation and the policy node."""
