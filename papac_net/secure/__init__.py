"""Mutual TLS and access control for a papac-net table (docs/deploy.md).

- :mod:`.certs`: a lab CA and one certificate per node, made with ``cryptography``;
- :mod:`.acl`: the router's access control, generated from the wire contract's
  :data:`papac_net.wire.contract.PUBLISHERS`;
- :mod:`.configs`: the Zenoh configs (one client config per node, one router config);
- :mod:`.cli`: ``papac certs``;
- :mod:`.demo`: ``papac demo --secure``.
"""
