"""The twomass command line: ``main`` and one ``cmd_*`` module per subcommand."""
