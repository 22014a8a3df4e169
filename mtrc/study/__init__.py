"""User studies built in (seed 6.3): a study store, TOML plans, per-trial metrics, export and
an HTML report.

The package imports nothing from ``mtrc.server``: the server uses it for its study routes, the
CLI for ``mtrc study``; where a metric needs a replay, the caller passes the replayed records.
"""
