"""fleet.wire: the contract every fleet process speaks, and nothing else.

- ``keys``: every key expression of a run; ``messages``: every message's schema, encoding and
  checks; ``actions``: the action codes; ``errors``: the one exception root;
- ``world_config``, ``learner_config``, ``spec``: the plain configuration a run is made of;
- ``transport``: Zenoh configuration and the few queries a client makes (the one module here
  that imports zenoh, and only where a session is opened).

It imports no numpy and no other fleet package except ``fleet.runtime``. Importing this
package imports none of its modules (the lean agent takes only what it needs).
"""
