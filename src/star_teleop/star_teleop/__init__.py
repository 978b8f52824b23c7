"""Data collection: skeleton-glove and tracker teleoperation (glove FK, orientation-aware DexPilot retargeting), the MCAP recorder and the 30 Hz dataset export. No PyTorch."""
