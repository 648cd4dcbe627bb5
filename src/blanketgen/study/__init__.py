"""BlanketSet study tools (dissertation chapters 5 and 6): survey analysis, recording plan."""
