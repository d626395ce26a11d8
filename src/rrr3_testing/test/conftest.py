"""Set-up of the rrr3_testing tests: pytest's ``pytester`` (a pytest session run inside a test,
to see the plugin as a user's session sees it)."""

pytest_plugins = ["pytester"]
