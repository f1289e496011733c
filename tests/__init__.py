"""The test suite. A package, so that every module imports its helpers the same way
(`from tests.support import ...`) however pytest is started; see tests/support/."""
