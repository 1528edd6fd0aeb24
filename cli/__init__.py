"""The ``fk`` command line: a thin front end over fkcore."""
