"""Fills bench/calibration_template.md with the sweep tables of
docs/calibration/ and writes docs/calibration.md (run by calibration.sh)."""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main():
    template = (ROOT / "bench" / "calibration_template.md").read_text()

    def table(match):
        text = (ROOT / "docs" / "calibration" / match.group(1) / "sweep.md").read_text()
        return text.split("\n", 2)[2].strip()  # without the title line

    (ROOT / "docs" / "calibration.md").write_text(re.sub(r"\{(\w+)\}", table, template))
    print("wrote docs/calibration.md")


if __name__ == "__main__":
    main()
