"""Independent references that the tests and benchmarks check diffterra against.

`scipy_reference`: the Bekker–Wong model written straight from the paper's equations with
plain floats, adaptive quadrature and Brent's method (SciPy, a `dev` dependency: import it
only where SciPy is installed). Nothing in diffterra's own code imports this package.
"""
