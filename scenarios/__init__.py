"""The bundled scenarios, installed as the package data codesign.bundled.scenarios.

pyproject.toml maps this folder into the package (this file makes it a
package that setuptools' editable install can map); codesign.bundled
reads it through importlib.resources, and every command accepts a
scenario's file stem (``quick``) in place of its path.
"""
