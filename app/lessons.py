"""Lessons: Markdown files with TOML front matter, validated on load.

A lesson file is

    +++
    id = "the-last-moment"
    title = "The Last Moment problem"
    summary = "..."
    [[steps]]
    title = "A trap with a reward"      # the "## " heading of this step's text below
    view = "last-moment"                 # a dashboard view id
    settings = { compare = true, time_limit = 2, gamma = 1.0 }   # the common controls
    options = { "Show the exact solution" = true }                # the view's own controls
    try = "..."                          # a "try this" prompt (optional)
    question = "..."                     # a question (optional) ...
    answer = "..."                       # ... whose answer is revealed on demand
    [numbers]
    "0.25" = "last_moment_value_t2"      # a number written in the text, and its claim
    +++

    ## A trap with a reward
    Text, with {{claim:last_moment_p_jump_t2}} where a computed number goes.

Every number the text states is either such a placeholder or listed under `[numbers]` with
the claim (`tl_core.claims`) that checks it. A malformed file is reported with its file and
line; the other lessons load.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.views import VIEWS
from tl_core import claims
from tl_core.paths import data_folder

LESSONS_DIR = data_folder("app", "lessons")  # the checkout's lessons/, or the installed copy
SETTINGS = {
    "ta": bool,
    "peb": bool,
    "compare": bool,
    "gamma": float,
    "time_limit": int,
    "seeds": int,
}
PLACEHOLDER = re.compile(r"\{\{claim:([a-z0-9_]+)\}\}")
ID = re.compile(r"^[a-z0-9][a-z0-9-]*$")


class LessonError(ValueError):
    def __init__(self, path: Path, line: int, message: str) -> None:
        super().__init__(f"{path}:{line}: {message}")
        self.path, self.line, self.message = path, line, message


@dataclass(frozen=True)
class Step:
    title: str
    text: str  # Markdown, placeholders left in (`render` fills them)
    view: str
    settings: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    try_this: str = ""
    question: str = ""
    answer: str = ""


@dataclass(frozen=True)
class Lesson:
    id: str
    title: str
    summary: str
    path: Path
    steps: tuple[Step, ...]
    numbers: dict[str, str]

    def as_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "title": self.title,
            "summary": self.summary,
            "file": str(self.path),
            "steps": [
                {
                    "title": s.title,
                    "view": s.view,
                    "settings": s.settings,
                    "options": s.options,
                    "try": s.try_this,
                    "question": s.question,
                }
                for s in self.steps
            ],
        }


def render(text: str) -> str:
    """The text with every claim placeholder replaced by the code's number."""
    return PLACEHOLDER.sub(lambda match: claims.value(match.group(1)), text)


def _line_of(source: str, needle: str, occurrence: int = 0, start: int = 0) -> int:
    position = start
    for _ in range(occurrence + 1):
        found = source.find(needle, position)
        if found < 0:
            return 1
        position = found + 1
    return source.count("\n", 0, position - 1) + 1


def parse_lesson(path: Path) -> Lesson:
    source = path.read_text(encoding="utf-8")
    if not source.startswith("+++\n"):
        raise LessonError(path, 1, "a lesson starts with a '+++' line and TOML front matter")
    end = source.find("\n+++\n", 4)
    if end < 0:
        raise LessonError(path, 1, "the front matter has no closing '+++' line")
    front, body = source[4 : end + 1], source[end + 5 :]
    body_line = source.count("\n", 0, end + 5) + 1
    try:
        meta = tomllib.loads(front)
    except tomllib.TOMLDecodeError as error:
        match = re.search(r"line (\d+)", str(error))
        line = int(match.group(1)) + 1 if match else 1
        raise LessonError(path, line, f"bad front matter: {error}") from None

    for key, kind in (("id", str), ("title", str)):
        if not isinstance(meta.get(key), kind) or not meta[key]:
            raise LessonError(path, 2, f"the front matter needs a non-empty {key!r}")
    if not ID.match(meta["id"]):
        raise LessonError(path, _line_of(source, "id ="), f"bad id {meta['id']!r}")
    steps_meta = meta.get("steps")
    if not isinstance(steps_meta, list) or not steps_meta:
        raise LessonError(path, 2, "the front matter needs at least one [[steps]]")

    sections = _sections(body, body_line)
    steps = []
    for index, step in enumerate(steps_meta):
        line = _line_of(source, "[[steps]]", index)
        steps.append(_step(path, line, index, step, sections))
    if len(sections) != len(steps):
        extra = [title for title in sections if title not in {s.title for s in steps}]
        raise LessonError(
            path,
            sections[extra[0]][1] if extra else body_line,
            f"{len(sections)} '## ' sections for {len(steps)} steps"
            + (f": no step for {extra[0]!r}" if extra else ""),
        )
    numbers = meta.get("numbers", {})
    if not isinstance(numbers, dict):
        raise LessonError(path, _line_of(source, "[numbers]"), "[numbers] must be a table")
    for number, name in numbers.items():
        if name not in claims.CLAIMS:
            raise LessonError(
                path,
                _line_of(source, f'"{number}"'),
                f"unknown claim {name!r} for the number {number}",
            )
    for step in steps:
        for text in (step.text, step.try_this, step.question, step.answer):
            for name in PLACEHOLDER.findall(text):
                if name not in claims.CLAIMS:
                    raise LessonError(
                        path, _line_of(source, "{{claim:" + name), f"unknown claim {name!r}"
                    )
    return Lesson(
        meta["id"], meta["title"], str(meta.get("summary", "")), path, tuple(steps), dict(numbers)
    )


def _sections(body: str, first_line: int) -> dict[str, tuple[str, int]]:
    """'## ' heading -> (its text, its line)."""
    sections: dict[str, tuple[str, int]] = {}
    title, lines, start = None, [], first_line
    for offset, line in enumerate(body.split("\n")):
        if line.startswith("## "):
            if title is not None:
                sections[title] = ("\n".join(lines).strip(), start)
            title, lines, start = line[3:].strip(), [], first_line + offset
        elif title is not None:
            lines.append(line)
    if title is not None:
        sections[title] = ("\n".join(lines).strip(), start)
    return sections


def _step(path: Path, line: int, index: int, step: Any, sections) -> Step:
    if not isinstance(step, dict):
        raise LessonError(path, line, "a step must be a table")
    title = step.get("title")
    if not isinstance(title, str) or not title:
        raise LessonError(path, line, f"step {index + 1} needs a title")
    if title not in sections:
        raise LessonError(path, line, f"step {title!r} has no '## {title}' section")
    view = step.get("view")
    if view not in VIEWS:
        raise LessonError(
            path, line, f"step {title!r}: unknown view {view!r}; views: " + ", ".join(VIEWS)
        )
    settings = step.get("settings", {})
    if not isinstance(settings, dict):
        raise LessonError(path, line, f"step {title!r}: settings must be a table")
    for key, value in settings.items():
        kind = SETTINGS.get(key)
        if kind is None:
            raise LessonError(
                path,
                line,
                f"step {title!r}: unknown setting {key!r}; settings: {', '.join(SETTINGS)}",
            )
        valid = (
            isinstance(value, bool)
            if kind is bool
            else isinstance(value, int | float) and not isinstance(value, bool)
        )
        if kind is int and valid:
            valid = float(value).is_integer()
        if not valid:
            raise LessonError(path, line, f"step {title!r}: {key} must be a {kind.__name__}")
    if "gamma" in settings and not 0 <= settings["gamma"] <= 1:
        raise LessonError(path, line, f"step {title!r}: gamma must be in [0, 1]")
    if "time_limit" in settings and settings["time_limit"] < 1:
        raise LessonError(path, line, f"step {title!r}: time_limit must be at least 1")
    if "seeds" in settings and not 1 <= settings["seeds"] <= 30:
        raise LessonError(path, line, f"step {title!r}: seeds must be in 1..30")
    options = step.get("options", {})
    if not isinstance(options, dict):
        raise LessonError(path, line, f"step {title!r}: options must be a table")
    texts = {key: step.get(key, "") for key in ("try", "question", "answer")}
    for key, value in texts.items():
        if not isinstance(value, str):
            raise LessonError(path, line, f"step {title!r}: {key} must be text")
    if texts["answer"] and not texts["question"]:
        raise LessonError(path, line, f"step {title!r}: an answer needs a question")
    return Step(
        title,
        sections[title][0],
        view,
        dict(settings),
        dict(options),
        texts["try"],
        texts["question"],
        texts["answer"],
    )


@dataclass
class LessonSet:
    lessons: list[Lesson]
    errors: list[LessonError]


def load_lessons(directory: Path | None = None) -> LessonSet:
    """Every `*.md` lesson in the directory, in file-name order; bad ones as errors. A file
    named in capitals (`INSTRUCTOR.md`) is notes, not a lesson."""
    directory = Path(directory) if directory is not None else LESSONS_DIR
    lessons, errors, seen = [], [], {}
    for path in sorted(p for p in directory.glob("*.md") if not p.stem.isupper()):
        try:
            lesson = parse_lesson(path)
        except LessonError as error:
            errors.append(error)
            continue
        except (OSError, UnicodeDecodeError) as error:
            errors.append(LessonError(path, 1, f"cannot read it: {error}"))
            continue
        if lesson.id in seen:
            errors.append(
                LessonError(path, 2, f"the id {lesson.id!r} is taken by {seen[lesson.id].name}")
            )
            continue
        seen[lesson.id] = path
        lessons.append(lesson)
    return LessonSet(lessons, errors)


NUMBER = re.compile(r"(?<![\w.])[−-]?\d+(?:[.,]\d+)*%?")
EXEMPT_BEFORE = re.compile(r"(equations?|Figs?\.|sections?|step|Lesson|lesson)\s*$", re.IGNORECASE)


def normalise_number(text: str) -> str:
    """The same number however it was typed: "+1", "1"; "−1" (a minus sign), "-1"."""
    return text.replace("−", "-").lstrip("+")


def unchecked_numbers(lesson: Lesson) -> list[str]:
    """Numbers the lesson's text states that no claim checks (should be none)."""
    mapped = {normalise_number(number) for number in lesson.numbers}
    found = []
    for step in lesson.steps:
        for text in (step.text, step.try_this, step.question, step.answer):
            found += [n for n in stated_numbers(text) if normalise_number(n) not in mapped]
    return sorted(set(found))


def stated_numbers(text: str) -> list[str]:
    """Numbers in prose that are neither claim placeholders nor references (equation 2,
    Fig. 7, section 3.4, a year), nor inside code or $math$."""
    text = PLACEHOLDER.sub(" ", text)
    text = re.sub(r"```.*?```", " ", text, flags=re.DOTALL)
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\$[^$]*\$", " ", text)
    found = []
    for match in NUMBER.finditer(text):
        number = normalise_number(match.group(0))
        before = text[max(0, match.start() - 12) : match.start()]
        if EXEMPT_BEFORE.search(before) or re.fullmatch(r"(19|20)\d\d", number):
            continue
        found.append(number)
    return found
