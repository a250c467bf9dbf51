"""Fills a report template: each {path} (relative to docs/) becomes that
table file without its title line.  Used by calibration.sh and studies.sh.

    python bench/fill_report.py bench/calibration_template.md docs/calibration.md
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def fill(template: str) -> str:
    def table(match):
        text = (ROOT / "docs" / match.group(1)).read_text()
        return text.split("\n", 2)[2].strip()

    return re.sub(r"\{([\w/.-]+\.md)\}", table, template)


def main(argv):
    template, output = (pathlib.Path(a) for a in argv)
    output.write_text(fill(template.read_text()))
    print(f"wrote {output}")


if __name__ == "__main__":
    main(sys.argv[1:])
