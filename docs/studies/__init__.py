"""Recorded studies; d_pareto/pareto.md is installed as the package data
codesign.bundled.studies (the report's default Pareto fronts).

pyproject.toml maps this folder into the package (this file makes it a
package that setuptools' editable install can map).
"""
