"""Studies, reports and the ``bridgelife`` command line."""
