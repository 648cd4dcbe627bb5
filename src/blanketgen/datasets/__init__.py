"""Readers and writers of mocap datasets (3DPW)."""
