"""The 30 Hz training dataset: as-of alignment of an episode's streams, HDF5 episode files,
normalization statistics, and the exporter that makes them from recorded MCAP episodes.

``layout`` and ``reader`` import neither ROS nor torch, so a training machine reads a dataset
with h5py and numpy alone.
"""
