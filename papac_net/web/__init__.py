"""A person at the table in the browser: ``papac web`` (node and server), the page, ``papac play``."""
