"""What the tests share, and nothing that is itself a test:

  reference   an independent renderer (numpy only, never imports vecillus): a point-sampled
              z-buffer and visible feature-edge samples, written from tests/CONTRACT.md alone
  oracle      the paper's shading equations in their direct form (numpy only), which the
              shading models' ramps are held to
  compare     our output against the reference: face-id images, line precision and recall,
              fragment coverage and overlap
  helpers     run the CLI as a subprocess or in a fork of the test process, describe its
              result, snapshot folders, read the README's code blocks
  bench       import a module of benchmarks/ (the benchmarks are scripts, not a package)

Fixtures shared by several test modules are in tests/conftest.py.
"""
