"""Body models behind one interface: anny (default) and SMPL (user-supplied files)."""
