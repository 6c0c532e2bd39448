"""Recordings as data for analysts: `Recording` (tables and arrays) and the export of
`its export` (files for other tools)."""
