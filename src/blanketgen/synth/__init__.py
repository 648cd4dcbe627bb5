"""BlanketSet in silico (seed chapter 8's next step): fully synthetic in-bed recordings,
a scene source beside 3DPW."""
