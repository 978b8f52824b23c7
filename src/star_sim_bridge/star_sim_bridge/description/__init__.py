"""Generated robot description (MJCF): one source of truth for MuJoCo and pinocchio."""
