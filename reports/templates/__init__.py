"""Typst templates of the PDF reports (``report.typ``: renders the document model JSON)."""
