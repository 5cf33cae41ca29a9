"""A study's results out of the database and trials into it: the report (tables and
statistics), the CSV exports (long: one row per trial; wide: the report's tables;
items: every questionnaire answer; audit: the audit trail; codebook: every exported
column described), and the long CSV import, all or nothing and linear in the rows."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import cast

from sqlalchemy import Dialect, Executable, Table, bindparam, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server import offload
from server.db.engine import TextError
from server.db.models import (
    Participant,
    ParticipantIdentity,
    QuestionnaireResponse,
    Study,
    Trial,
)
from server.study.codebook import EXPORT_FORMATS
from server.study.csv_format import (
    IDENTITY_COLUMNS,
    MARK_COLUMNS,
    MAX_PARTICIPANTS,
    STUDY_COLUMNS,
    CsvImportError,
    ImportedTrial,
    parse_long_csv,
    write_audit_csv,
    write_codebook_csv,
    write_items_csv,
    write_long_csv,
    write_wide_csv,
)
from server.study.statistics import QuestionnaireResult, TrialResult, study_report
from server.study.store_base import (
    DEFAULT_TIMING,
    TIMING_RULES,
    StoreBase,
    StudyConflict,
    StudyError,
    _now,
    _number_participant,
    account_of,
    check_conditions,
    check_penalty,
)


class StudyExchange(StoreBase):
    """The report, the CSV exports and the long CSV import."""

    def report(self, study_id: int) -> dict:
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            trials, responses = self._results(session, study)
            interfaces, courses = list(study.interfaces), list(study.courses)
            name, timing = study.name, study.timing or DEFAULT_TIMING
        report = study_report(interfaces, courses, trials, responses)
        # Which clock the travel times are (a trial on a rig without a course model is
        # counted Start to Stop even so: its own `timing` says so).
        return {"study": name, "timing": timing, **report}

    @staticmethod
    def _results(session: Session, study: Study
                 ) -> tuple[list[TrialResult], list[QuestionnaireResult]]:
        rows = session.execute(
            select(Trial, Participant.code).join(Participant)
            .where(Participant.study_id == study.id, Trial.counted.is_(True),
                   Trial.state == "completed")).all()
        trials: list[TrialResult] = []
        for t, code in rows:
            # A completed trial has both times: stop_trial and finish_trial give them, and
            # the import refuses a completed row without a travel time.
            assert t.travel_time_s is not None and t.total_time_s is not None
            trials.append(TrialResult(participant=code, interface=t.interface,
                                      course=t.course, travel_time_s=t.travel_time_s,
                                      pins=t.pins, total_time_s=t.total_time_s))
        latest: dict[tuple[str, str, str], QuestionnaireResponse] = {}
        responses = session.execute(
            select(QuestionnaireResponse, Participant.code).join(Participant)
            .where(Participant.study_id == study.id)
            .order_by(QuestionnaireResponse.id)).all()
        for response, code in responses:
            latest[(code, response.interface, response.instrument)] = response
        results = []
        for (code, interface, instrument), response in sorted(latest.items()):
            if instrument == "sus":
                results.append(QuestionnaireResult(code, interface, "sus", response.score))
            else:
                results.append(QuestionnaireResult(code, interface, "tlx_raw", response.score))
                if response.weighted_score is not None:
                    results.append(QuestionnaireResult(code, interface, "tlx_weighted",
                                                       response.weighted_score))
        return trials, results

    def export_long(self, study_id: int, include_identities: bool = False) -> str:
        """One row per trial, every field; names and contacts only when asked for."""
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            rows = session.execute(
                select(Trial, Participant).join(Participant)
                .where(Participant.study_id == study.id)
                .order_by(Participant.number, Trial.order_index, Trial.number)).all()
            definition = {"study_interfaces": " ".join(study.interfaces),
                          "study_courses": " ".join(study.courses),
                          "study_penalty_per_pin_s": study.penalty_per_pin_s,
                          "study_counterbalancing": study.counterbalancing,
                          "study_timing": study.timing or DEFAULT_TIMING}
            if set(definition) != set(STUDY_COLUMNS):  # the codebook grew: fill it in here
                raise ValueError(f"study columns {sorted(set(STUDY_COLUMNS))} are not "
                                 f"the definition's {sorted(definition)}")
            marks = self._study_trial_marks(session, study.id)
            out = []
            for trial, participant in rows:
                mark = marks.get((participant.code, trial.number), {})
                original = mark.get("original") or {}
                record = {"study": study.name, "participant": participant.code,
                          "trial": trial.number, "interface": trial.interface,
                          "course": trial.course, "state": trial.state,
                          "attempt": trial.attempt, "started_at": trial.started_at,
                          "ended_at": trial.ended_at,
                          "travel_time_s": trial.travel_time_s, "pins": trial.pins,
                          "penalty_s": trial.penalty_s, "total_time_s": trial.total_time_s,
                          "counted": trial.counted, "abort_reason": trial.abort_reason,
                          "reorder_reason": trial.reorder_reason, "notes": trial.notes,
                          "timing": trial.timing, "course_time_s": trial.course_time_s,
                          "manual_time_s": trial.manual_time_s,
                          "corrected": "original" in mark,
                          "original_travel_time_s": original.get("travel_time_s"),
                          "original_pins": original.get("pins"),
                          "correction_reason": mark.get("correction_reason", ""),
                          "redo_reason": mark.get("redo_reason", ""), **definition}
                if include_identities:
                    identity = session.get(ParticipantIdentity, participant.id)
                    record["name"] = identity.name if identity else ""
                    record["contact"] = identity.contact if identity else ""
                out.append(record)
        return write_long_csv(out, (*MARK_COLUMNS, *STUDY_COLUMNS,
                                    *(IDENTITY_COLUMNS if include_identities else ())))

    def export_wide(self, study_id: int) -> str:
        """The report's per-course tables, rounded for reading (see the codebook)."""
        report = self.report(study_id)
        return write_wide_csv(report, report["interfaces"], report["course_names"])

    def export_items(self, study_id: int) -> str:
        """Every questionnaire response, one row each: every SUS item, TLX rating, tally
        and pair choice (and the pair's place and side when stored), with the scores;
        `latest` marks the response the report counts."""
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            interfaces = {name: index for index, name in enumerate(study.interfaces)}
            responses = session.execute(
                select(QuestionnaireResponse, Participant.code, Participant.number)
                .join(Participant).where(Participant.study_id == study.id)
                .order_by(QuestionnaireResponse.id)).all()
            latest = {(r.participant_id, r.interface, r.instrument): r.id
                      for r, _, _ in responses}
            ordered = sorted(responses, key=lambda found: (
                found[2], interfaces.get(found[0].interface, len(interfaces)),
                found[0].instrument, found[0].id))
            rows = [{"study": study.name, "participant": code, "interface": r.interface,
                     "instrument": r.instrument, "response": r.id,
                     "answered_at": r.created_at,
                     "latest": latest[(r.participant_id, r.interface, r.instrument)] == r.id,
                     "answers": r.answers, "score": r.score,
                     "weighted_score": r.weighted_score}
                    for r, code, _ in ordered]
        return write_items_csv(rows)

    def export_audit(self, study_id: int) -> str:
        """The study's audit trail, oldest first."""
        entries = self.audit(study_id)
        return write_audit_csv(self._study_name(study_id), entries)

    def export_codebook(self, study_id: int) -> str:
        """Every column of every export, for this study's interfaces and courses."""
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            interfaces, courses = list(study.interfaces), list(study.courses)
        return write_codebook_csv(interfaces, courses)

    def _study_name(self, study_id: int) -> str:
        with self.sessions.begin() as session:
            return self._study(session, study_id).name

    def export(self, study_id: int, format: str, include_identities: bool = False) -> str:
        """The export `format` (one of EXPORT_FORMATS) of a study as CSV text; names and
        contacts only in the long one, when asked for."""
        if format not in EXPORT_FORMATS:
            raise StudyError(f"format: {format!r} is not an export; one of "
                             f"{', '.join(EXPORT_FORMATS)}")
        if include_identities and format != "long":
            raise StudyError("identities: only the long format has names and contacts")
        if format == "long":
            return self.export_long(study_id, include_identities)
        writers: dict[str, Callable[[int], str]] = {
            "wide": self.export_wide, "items": self.export_items,
            "audit": self.export_audit, "codebook": self.export_codebook}
        return writers[format](study_id)

    def import_long(self, text: str, study_name: str, account: str | None = None) -> dict:
        """Import trials from a long CSV into a study, all or nothing. A new study takes
        its definition from the file's study columns (an export's), else the interfaces
        and courses in order of first appearance; an existing one refuses unknown ones.
        Unknown participants are created; a trial that is already there (same participant
        and trial number) is not added again. A trial exported while it ran comes in
        interrupted: it did not end where it ran, and cannot end here.

        Linear in the rows. The file is read and checked before the transaction, in the
        offload worker process (the server's web loop keeps its interpreter lock); inside
        it the study's trials are read once and the new ones written in bulk, so other
        writers (pairing, a running trial's telemetry) wait a moment, not the import.
        One audit entry, under `account`, records the import."""
        existing = self.find_study(study_name)
        penalty = existing["penalty_per_pin_s"] if existing is not None else 5.0
        imported = offload.call_list(parse_long_csv, text, penalty)
        if not imported:
            raise StudyError("the file has no trials")
        named = list(dict.fromkeys(row.study for row in imported if row.study))
        if len(named) > 1:
            raise StudyError(f"column study: the file holds trials of several studies "
                             f"({', '.join(named)}); import them one at a time")
        new_study: dict | None = None
        if existing is None:
            definition = _study_definition(imported)
            new_study = {
                "interfaces": (definition["study_interfaces"].split()
                               if "study_interfaces" in definition
                               else list(dict.fromkeys(row.interface for row in imported))),
                "courses": (definition["study_courses"].split()
                            if "study_courses" in definition
                            else list(dict.fromkeys(row.course for row in imported))),
                "counterbalancing": definition.get("study_counterbalancing", "blocked")}
            timing = definition.get("study_timing")
            if "study_penalty_per_pin_s" in definition:
                penalty = check_penalty(float(definition["study_penalty_per_pin_s"]))
                imported = offload.call_list(parse_long_csv, text, penalty)
            new_study["penalty_per_pin_s"] = penalty
            # The definition is checked now, not under the lock.
            check_conditions("interfaces", new_study["interfaces"])
            check_conditions("courses", new_study["courses"])
            interfaces, courses = new_study["interfaces"], new_study["courses"]
        else:
            interfaces, courses = existing["interfaces"], existing["courses"]
            timing = None
        for row in imported:
            for kind, value, known in (("interface", row.interface, interfaces),
                                       ("course", row.course, courses)):
                if value not in known:
                    raise CsvImportError(row.row, kind, f"{value!r} is not one of the "
                                         f"study's {kind}s {list(known)}")

        def work(session: Session) -> dict:
            study = session.scalar(select(Study).where(Study.name == study_name))
            if (study is None) != (existing is None) or (
                    study is not None and (study.penalty_per_pin_s != penalty
                                           or list(study.interfaces) != interfaces
                                           or list(study.courses) != courses)):
                raise StudyConflict(f"study {study_name!r} changed while the file was "
                                    "read; nothing was imported, import it again")
            # Planned from what the study holds now, before any lock: other writers wait
            # only for the writes (a collision with one of them plans again).
            plan = _plan_import(session, None if study is None else study.id, imported)
            if study is None:
                assert new_study is not None  # no study before either: checked above
                study = self._insert_study(session, study_name, **new_study)
                if timing is not None:
                    study.timing = timing
            else:
                study = self._lock_study(session, study.id)
            return self._apply_import(session, study, plan, account_of(account),
                                      created=existing is None)
        return self._write(work)

    def _apply_import(self, session: Session, study: Study, plan: _ImportPlan,
                      account: str, created: bool = False) -> dict:
        """An import's plan written into the locked study in a few bulk statements:
        participants created, planned trials filled in, new trials added, and one audit
        entry for it."""
        ids = dict(plan.participant_ids)
        if plan.created:
            names = ("study_id", "code", "number", "notes", "created_at")
            bind = _bound(session.get_bind().dialect, names, PARTICIPANTS_TABLE)
            now = _now()
            _execute_many(session, PARTICIPANTS_TABLE.insert(),
                          f"INSERT INTO participants ({', '.join(names)}) VALUES "
                          "({}, {}, {}, {}, {})", names,
                          [bind((study.id, code, number, "", now))
                           for code, number, _ in plan.created])
            ids.update(session.execute(select(Participant.code, Participant.id).where(
                Participant.study_id == study.id)).all())
            for code, _, identity in plan.created:
                if any(identity.values()):  # an export made with identities
                    session.add(ParticipantIdentity(participant_id=ids[code], **identity))
            session.flush()
        trials = TRIALS_TABLE
        if plan.fills:
            fill_ids = [fill[-1] for fill in plan.fills]
            for start in range(0, len(fill_ids), 500):
                # Still planned, and locked for the update (PostgreSQL; SQLite's lock is
                # the whole database, taken already): a trial started meanwhile is not
                # overwritten.
                changed = session.scalars(
                    select(Trial.id).where(Trial.id.in_(fill_ids[start:start + 500]),
                                           Trial.state != "planned")
                    .with_for_update()).first()
                if changed is not None:
                    raise IntegrityError("trial changed during the import", None,
                                         ValueError(changed))
            _execute_many(session, trials.update()
                          .where(trials.c.id == bindparam("fill_id"))
                          .values({name: bindparam(name) for name in FILLED_COLUMNS}),
                          f"UPDATE trials SET {', '.join(f'{n} = {{}}' for n in FILLED_COLUMNS)}"
                          " WHERE id = {}", (*FILLED_COLUMNS, "fill_id"),
                          plan.fills)
        if plan.additions:
            _execute_many(session, trials.insert(),
                          f"INSERT INTO trials ({', '.join(ADDED_COLUMNS)}) VALUES "
                          f"({', '.join('{}' for _ in ADDED_COLUMNS)})", ADDED_COLUMNS,
                          [(ids[addition[0]], *addition[1:]) for addition in plan.additions])
        self._check_counted(session, study)
        result = {"added": len(plan.fills) + len(plan.additions), "skipped": plan.skipped,
                  "participants_created": len(plan.created)}
        # One entry for the whole import, in its transaction; the trials it wrote are in
        # the long CSV it came from.
        self._audit(session, study.id, account, "import", self._study_target(study),
                    None, {**result, "created_study": created})
        return {"study": self._describe_study(session, study), **result}

    @staticmethod
    def _check_counted(session: Session, study: Study) -> None:
        """At most one counted completed trial per participant, interface and course."""
        seen: set[tuple[str, str, str]] = set()
        for code, interface, course in session.execute(
                select(Participant.code, Trial.interface, Trial.course).join(Participant)
                .where(Participant.study_id == study.id, Trial.counted.is_(True))
                .order_by(Participant.number, Trial.id)):
            if (code, interface, course) in seen:
                raise StudyError(f"counted: {code} has more than one counted trial for "
                                 f"{interface}/{course}")
            seen.add((code, interface, course))


def _imported_values(row: ImportedTrial) -> dict:
    """The columns an imported row sets on its trial. A trial that was running when
    exported comes in interrupted."""
    values = {name: getattr(row, name) for name in (
        "attempt", "started_at", "ended_at", "travel_time_s", "pins", "penalty_s",
        "total_time_s", "counted", "course_time_s", "manual_time_s", "timing")}
    for name in ("abort_reason", "reorder_reason", "notes"):
        values[name] = getattr(row, name) or ""
    values["state"] = row.state
    if row.state == "running":
        values["state"] = "interrupted"
        values["abort_reason"] = (row.abort_reason
                                  or "running when exported; imported as interrupted")
    values["source"] = "import"
    return values


FILLED_COLUMNS = ("attempt", "started_at", "ended_at", "travel_time_s", "pins", "penalty_s",
                  "total_time_s", "counted", "abort_reason", "reorder_reason", "notes",
                  "state", "source", "course_time_s", "manual_time_s", "timing")


DRIVER_PLACEHOLDERS = {"qmark": "?", "format": "%s", "pyformat": "%s"}


ADDED_COLUMNS = ("participant_id", "number", "order_index", "interface", "course",
                 *FILLED_COLUMNS)


# The models' tables, for the bulk statements. Declarative typing gives __table__ as a
# FromClause; a model declared with __tablename__ has a Table.
TRIALS_TABLE = cast(Table, Trial.__table__)


PARTICIPANTS_TABLE = cast(Table, Participant.__table__)


@dataclass
class _ImportPlan:
    """What an import writes: participants to create (code, number, identity), the ids
    of those there already, planned trials to fill in and trials to add (keyed by
    participant code until the new participants have ids)."""

    participant_ids: dict[str, int]
    created: list[tuple[str, int, dict[str, str]]]
    fills: list[tuple]  # FILLED_COLUMNS, then the trial's id
    additions: list[tuple]  # ADDED_COLUMNS, the participant's code first
    skipped: int


def _execute_many(session: Session, statement: Executable, driver_sql: str,
                  names: Sequence[str], rows: list[tuple]) -> None:
    """One statement for many rows of bound values (in the order of `names`, already
    through the columns' bind processors), handed to the driver as they are: SQLAlchemy's
    own executemany costs as much per row again, and the import holds the write lock
    meanwhile. `driver_sql` has {} for each value; other paramstyles take `statement`."""
    dialect = session.get_bind().dialect
    placeholder = DRIVER_PLACEHOLDERS.get(dialect.paramstyle)
    if placeholder is None:
        session.execute(statement, [dict(zip(names, row, strict=True)) for row in rows])
        return
    session.connection().exec_driver_sql(
        driver_sql.format(*(placeholder for _ in names)), rows)


def _bound(dialect: Dialect, names: Sequence[str],
           table: Table = TRIALS_TABLE) -> Callable[[Sequence], tuple]:
    """Values for the driver, in the order of `names`: each through its column's bind
    processor (timestamps, booleans), as SQLAlchemy would."""
    processors = ([table.c[name].type.bind_processor(dialect) for name in names]
                  if dialect.paramstyle in DRIVER_PLACEHOLDERS else [None] * len(names))

    def bind(values: Sequence) -> tuple:
        return tuple(value if process is None else process(value)
                     for process, value in zip(processors, values, strict=True))
    return bind


def _plan_import(session: Session, study_id: int | None,
                 imported: Sequence[ImportedTrial]) -> _ImportPlan:
    """Where each row of an import goes, from the study's participants and trials read
    once (None: a new study), in time linear in the rows. Trials to fill in and to add
    come as rows of values for the driver (see _execute_many)."""
    dialect = session.get_bind().dialect
    bind_fill = _bound(dialect, (*FILLED_COLUMNS, "id"))
    bind_added = _bound(dialect, ADDED_COLUMNS[1:])
    taken = [] if study_id is None else session.execute(
        select(Participant.id, Participant.code, Participant.number)
        .where(Participant.study_id == study_id)).all()
    ids = {code: participant_id for participant_id, code, _ in taken}
    numbers = {number for _, _, number in taken}
    codes = {code.lower() for code in ids}
    sheets: dict[str, _Sheet] = {code: _Sheet() for code in ids}
    created: list[tuple[str, int, dict[str, str]]] = []
    for row in imported:
        if row.participant in sheets:
            continue
        if len(sheets) >= MAX_PARTICIPANTS:
            raise CsvImportError(row.row, "participant", f"{len(sheets) + 1} participants; "
                                 f"a study has at most {MAX_PARTICIPANTS}")
        try:
            code, number = _number_participant(row.participant, numbers, codes)
        except StudyError as exc:
            raise CsvImportError(row.row, "participant", str(exc)) from None
        sheets[row.participant] = _Sheet()
        created.append((code, number, {key: row.extra.get(key) or ""
                                       for key in IDENTITY_COLUMNS}))
    if study_id is not None:
        by_id = {participant_id: code for code, participant_id in ids.items()}
        for trial in session.execute(
                select(Trial.id, Trial.participant_id, Trial.number, Trial.order_index,
                       Trial.interface, Trial.course, Trial.attempt, Trial.state,
                       Trial.source).join(Participant)
                .where(Participant.study_id == study_id).order_by(Trial.id)):
            sheets[by_id[trial.participant_id]].add(_SheetTrial(
                trial.id, trial.number, trial.order_index, trial.interface, trial.course,
                trial.attempt, trial.state, trial.source))
    fills: list[tuple] = []
    additions: list[tuple] = []
    skipped = 0
    for row in imported:
        sheet = sheets[row.participant]
        target = sheet.target(row)
        if target is None:
            skipped += 1
            continue
        values = _imported_values(row)
        for name, value in values.items():
            # The bulk statements bypass the flush that refuses these.
            if isinstance(value, str) and "\x00" in value:
                raise TextError(f"{name}: text may not contain the NUL character (\\x00)")
        sheet.filled(target, values["attempt"], values["state"])
        if target.id is None:
            additions.append((row.participant, *bind_added(
                (target.number, target.order_index, row.interface, row.course,
                 *(values[name] for name in FILLED_COLUMNS)))))
        else:
            fills.append(bind_fill((*(values[name] for name in FILLED_COLUMNS), target.id)))
    return _ImportPlan(ids, created, fills, additions, skipped)


@dataclass
class _SheetTrial:
    id: int | None  # None: added by this import
    number: int
    order_index: int
    interface: str
    course: str
    attempt: int
    state: str
    source: str


@dataclass
class _Sheet:
    """A participant's trials during an import, indexed so that each row finds its
    trial in constant time (a query per row made long imports quadratic)."""

    by_number: dict[int, _SheetTrial] = dataclass_field(default_factory=dict)
    by_cell: dict[tuple[str, str, int], _SheetTrial] = dataclass_field(
        default_factory=dict)
    max_number: int = 0
    max_order: int = -1

    def add(self, trial: _SheetTrial) -> None:
        self.by_number.setdefault(trial.number, trial)
        self.by_cell.setdefault((trial.interface, trial.course, trial.attempt), trial)
        self.max_number = max(self.max_number, trial.number)
        self.max_order = max(self.max_order, trial.order_index)

    def target(self, row: ImportedTrial) -> _SheetTrial | None:
        """Where an imported row goes: a new trial, a planned one it fills in, or None
        when the trial is there already. A row with a trial number is that trial of the
        participant; a row without one is the attempt of its interface and course (so a
        file of results can fill in run sheets planned in the console)."""
        if row.numbered:
            same = self.by_number.get(row.trial)
            if same is not None:
                if (same.interface, same.course) != (row.interface, row.course):
                    raise StudyError(
                        f"row {row.row}, column trial: {row.participant} trial {row.trial} "
                        f"exists already as {same.interface}/{same.course}, the file says "
                        f"{row.interface}/{row.course}")
                return same if same.state == "planned" and same.source != "import" else None
            number = row.trial
        else:
            same = self.by_cell.get((row.interface, row.course, row.attempt))
            if same is not None:
                return same if same.state == "planned" else None
            number = self.max_number + 1
        trial = _SheetTrial(None, number, self.max_order + 1, row.interface, row.course,
                            row.attempt, "planned", "import")
        self.add(trial)
        return trial

    def filled(self, trial: _SheetTrial, attempt: int, state: str) -> None:
        """The row's values are now the trial's: later rows see them."""
        cell = (trial.interface, trial.course, trial.attempt)
        if self.by_cell.get(cell) is trial and attempt != trial.attempt:
            del self.by_cell[cell]
        trial.attempt, trial.state, trial.source = attempt, state, "import"
        self.by_cell.setdefault((trial.interface, trial.course, attempt), trial)


def _study_definition(imported: Sequence[ImportedTrial]) -> dict[str, str]:
    """The study columns of a file (an export's), which every row that has them must
    agree on: a file holds one study."""
    found: dict[str, tuple[int, str]] = {}
    for row in imported:
        for column in STUDY_COLUMNS:
            value = row.extra.get(column, "")
            if not value:
                continue
            first = found.setdefault(column, (row.row, value))
            if first[1] != value:
                raise CsvImportError(row.row, column, f"{value!r} differs from row "
                                     f"{first[0]}'s {first[1]!r}: a file holds one study")
    definition = {column: value for column, (_, value) in found.items()}
    if "study_timing" in definition:
        first_row, value = found["study_timing"]
        if value.lower() not in TIMING_RULES:
            raise CsvImportError(first_row, "study_timing", f"{value!r} is not a timing "
                                 f"rule (one of {', '.join(TIMING_RULES)})")
        definition["study_timing"] = value.lower()
    if "study_penalty_per_pin_s" in definition:
        first_row, value = found["study_penalty_per_pin_s"]
        try:
            float(value.replace(",", "."))
        except ValueError:
            raise CsvImportError(first_row, "study_penalty_per_pin_s",
                                 f"{value!r} is not a number") from None
        definition["study_penalty_per_pin_s"] = value.replace(",", ".")
    return definition

