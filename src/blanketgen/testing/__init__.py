"""Scaffolding for the tests and the benchmarks, not part of the pipeline: synthetic inputs
in the formats BlanketGen reads (3DPW-format sequence roots, SMPL-format model files, Python
2 pickles). It imports only numpy, scipy and Pillow, so the unit tests can use it freely."""
