"""BlanketSet in silico (the next step of the dissertation's chapter 8): fully synthetic in-bed recordings,
a scene source beside 3DPW."""
