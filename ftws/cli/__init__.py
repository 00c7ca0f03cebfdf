"""The ``ftws`` command line: :mod:`ftws.cli.main` builds the parser from one module per subcommand;
:mod:`ftws.cli.common` holds what they share."""
