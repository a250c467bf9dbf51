"""The bundled FMU sources, installed as the package data codesign.bundled.fmus.

pyproject.toml maps this folder into the package (this file makes it a
package that setuptools' editable install can map); codesign.bundled
reads it through importlib.resources.
"""
