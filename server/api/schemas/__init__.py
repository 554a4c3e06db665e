"""Pydantic schemas of the REST API: a Create/Update/Public family per entity (one module each)."""
