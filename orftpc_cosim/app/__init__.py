"""The application: scenario files, the runner that builds and runs one system per variant,
metrics, figures and the ``orftpc-cosim`` command line."""
