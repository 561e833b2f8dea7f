"""fleet.mediator: the mediator process (the paper's section 5.1: "a mediator agent ... with an
overview of the environment"). ``jams.py`` is its pure logic; ``node.py`` the process."""
