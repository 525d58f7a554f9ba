"""The network shell: each node is its own process and ``papac`` subcommand.

A node is a thin loop: decode input (strictly, through :class:`~papac_net.wire.Inbox`),
call the pure core, publish.  :mod:`papac_net.nodes.node` holds what they share.
"""
