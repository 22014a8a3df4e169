"""The supervisor's desk: the live side of a study, between the study store, the server and
the two pages (the supervisor's ``/study`` and the operator's tablet).

It holds the active study and participant, starts, stops and aborts trials (each recorded by
the controlling tablet's session log), judges automatic success from the physics backend's
scene while a trial runs, and says what the tablet shows: the current task in words and its
timer, or the questionnaire that is due after a condition.

The server passes what the desk needs as functions (its clock [s], the controller's log file,
the scene), so this module imports nothing from ``mtrc.server``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import asdict
from typing import Any

from mtrc.study.errors import StudyRefusedError
from mtrc.study.plan import Plan
from mtrc.study.questionnaire import TLX_PAIRS, TLX_SCALES, check_answers
from mtrc.study.store import Outcome, OutcomeSource, Participant, Study, StudyStore, Trial
from mtrc.study.success import SuccessJudge

TITLES = {scale.key: scale.title for scale in TLX_SCALES}
KEPT_LOGS = "study-logs"
"""The folder of the record directory that keeps the trials' session logs (``_keep``)."""
APPROACH_WORDS = {
    "synergy_absolute": "Synergy abs.",
    "synergy_relative": "Synergy rel.",
    "fingertips": "Fingertips",
}
"""The tab a condition's approach is on (the tablet's words)."""


class StudyDesk:
    """The live study (module docstring).

    Args:
        store: the study store.
        now: the server's clock [s] (the touch logs' ``rt`` / 1000).
        log_file: the controlling tablet's session log (its name in the record directory),
            None when no tablet holds control.
        scene: the physics backend's ``state.scene``, None on other backends.
        settle_s: the server's gesture settle time (``gesture.settle_s``) [s], None where
            unknown: a condition that asks for another one cannot start (the page cannot
            change it).
    """

    def __init__(
        self,
        store: StudyStore,
        now: Callable[[], float],
        log_file: Callable[[], str | None],
        scene: Callable[[], Mapping[str, Any] | None],
        settle_s: float | None = None,
    ) -> None:
        self.store = store
        self._settle_s = settle_s
        self._now = now
        self._log_file = log_file
        self._scene = scene
        names = store.studies()
        self.study: Study | None = store.study(names[-1]) if names else None
        self.participant: Participant | None = None
        self._judge: SuccessJudge | None = None
        self._judged_trial: int | None = None
        running = self.running()
        if running is not None:  # a server that stopped mid-trial: carry on with it
            self.participant = store.participant(running.participant_id)
            self._judge_trial(running)

    def _judge_trial(self, trial: Trial) -> None:
        """Judge ``trial``'s success rule from now on."""
        self._judge = SuccessJudge(self._need_study().plan.task(trial.task).success)
        self._judged_trial = trial.id

    # -- choosing ------------------------------------------------------------------------------

    def _need_study(self) -> Study:
        if self.study is None:
            raise StudyRefusedError("no study yet: create one from a plan first")
        return self.study

    def _need_participant(self) -> Participant:
        if self.participant is None:
            raise StudyRefusedError("choose or enroll a participant first")
        return self.participant

    def create(self, plan_toml: str) -> Study:
        """A new study from a plan's TOML; it becomes the active study."""
        self._refuse_while_running()
        self.study = self.store.create_study(plan_toml, "the plan")
        self.participant = None
        return self.study

    def select(self, name: str) -> Study:
        self._refuse_while_running()
        self.study = self.store.study(name)
        self.participant = None
        return self.study

    def enroll(self, code: str) -> Participant:
        """Enroll ``code`` in the active study; they become the current participant."""
        self._refuse_while_running()
        self.participant = self.store.enroll(self._need_study().id, code.strip())
        return self.participant

    def choose(self, code: str) -> Participant:
        self._refuse_while_running()
        study = self._need_study()
        for participant in self.store.participants(study.id):
            if participant.code == code:
                self.participant = participant
                return participant
        raise StudyRefusedError(f"no participant {code} in {study.name}")

    def _refuse_while_running(self) -> None:
        if self.study is not None and self.store.running_trial(self.study.id) is not None:
            raise StudyRefusedError("a trial is running: stop or abort it first")

    # -- trials --------------------------------------------------------------------------------

    def running(self) -> Trial | None:
        return None if self.study is None else self.store.running_trial(self.study.id)

    def start(self) -> Trial:
        """Start the current participant's next trial, recorded by the controlling tablet.

        Raises:
            StudyRefusedError: no participant, no trial left, a questionnaire due, or no
                tablet in control.
        """
        participant = self._need_participant()
        due = self.questionnaire_due()
        if due is not None:
            raise StudyRefusedError(
                f"{participant.code} has not answered the questionnaire on {due} yet"
            )
        trial = self.store.next_trial(participant.id)
        if trial is None:
            raise StudyRefusedError(f"{participant.code} has done every trial")
        self._require_settle_time(trial)
        log = self._log_file()
        if log is None:
            raise StudyRefusedError("no tablet holds control: open the page on the tablet first")
        log = self._keep(log)
        started = self.store.start_trial(trial.id, server_ms=self._now() * 1000.0, log_file=log)
        self._judge_trial(started)
        self.sample()
        return started

    def _require_settle_time(self, trial: Trial) -> None:
        """Refuse a trial whose condition asks for a gesture settle time the server does not
        run with: the server's setting is fixed at its start, so the trial would not be what
        the plan says."""
        wanted = self._need_study().plan.condition(trial.condition).settings.settle_s
        if wanted is None or self._settle_s is None or wanted == self._settle_s:
            return
        raise StudyRefusedError(
            f"condition {trial.condition} needs a gesture settle time of {wanted:g} s but the "
            f"server runs with {self._settle_s:g} s: restart it with gesture.settle_s = "
            f"{wanted:g} (e.g. MTRC_GESTURE__SETTLE_S={wanted:g})"
        )

    def _keep(self, log: str) -> str:
        """The name under which a trial's session log outlives log retention: a hard link in
        ``RECORD/study-logs/`` (the same file, still growing while the session runs), which
        retention never deletes; the log's own name where no link can be made, or where the
        log is not in the record directory (an absolute path)."""
        if os.path.isabs(log):
            return log
        record_dir = self.store.path.parent
        source = record_dir / log
        kept = record_dir / KEPT_LOGS / source.name
        try:
            kept.parent.mkdir(exist_ok=True)
            if not kept.exists():
                os.link(source, kept)
        except OSError:
            return log
        return f"{KEPT_LOGS}/{source.name}"

    def sample(self) -> bool | None:
        """Feed the running trial's judge the current scene; its verdict so far."""
        trial = self.running()
        if trial is None or self._judge is None or self._judged_trial != trial.id:
            return None
        return self._judge.update(self._now(), self._scene())

    def _verdict(self, trial: Trial) -> Outcome | None:
        judge = self._judge
        if judge is None or self._judged_trial != trial.id or not judge.judged or judge.missing:
            return None
        return "success" if judge.met else "failure"

    def stop(self, outcome: Outcome | None = None) -> Trial:
        """End the running trial: the supervisor's ``outcome`` where given, else the automatic
        verdict where the task's rule could be judged, else none yet (mark it later)."""
        trial = self.running()
        if trial is None:
            raise StudyRefusedError("no trial is running")
        self.sample()
        self._note_reconnection(trial)
        auto = self._verdict(trial)
        source: OutcomeSource = "supervisor" if outcome is not None else "auto"
        ended = self.store.stop_trial(
            trial.id,
            server_ms=self._now() * 1000.0,
            outcome=outcome if outcome is not None else auto,
            source=source,
        )
        self._judge = None
        return ended

    def _note_reconnection(self, trial: Trial) -> None:
        """A note on ``trial`` when the tablet's session changed while it ran (a reload or a
        reconnection opens a new session log): its metrics cover the first log only."""
        now = self._log_file()
        started = None if trial.log_file is None else os.path.basename(trial.log_file)
        if now is None or started is None or os.path.basename(now) == started:
            return
        participant = self._need_participant()
        self.store.note(
            participant.study_id,
            f"the tablet's session changed during trial {trial.id}: its log continues in {now}; "
            "the trial's metrics cover its first log only",
            participant_id=participant.id,
            trial_id=trial.id,
        )

    def abort(self) -> Trial:
        trial = self.running()
        if trial is None:
            raise StudyRefusedError("no trial is running")
        self._judge = None
        return self.store.abort_trial(trial.id, server_ms=self._now() * 1000.0)

    def mark(self, trial_id: int, outcome: Outcome) -> Trial:
        return self.store.mark(trial_id, outcome, "supervisor")

    def note(self, text: str) -> None:
        study = self._need_study()
        running = self.running()
        self.store.note(
            study.id,
            text,
            participant_id=None if self.participant is None else self.participant.id,
            trial_id=None if running is None else running.id,
        )

    # -- questionnaires ------------------------------------------------------------------------

    def _required(self, plan: Plan) -> set[str]:
        q = plan.questionnaire
        return (
            ({"tlx"} if q.tlx else set())
            | ({"tlx_pairs"} if q.tlx_weighted else set())
            | ({"questions"} if q.questions else set())
        )

    def questionnaire_due(self) -> str | None:
        """The first condition the current participant has finished but not yet answered."""
        if self.study is None or self.participant is None:
            return None
        required = self._required(self.study.plan)
        trials = self.store.trials(participant_id=self.participant.id)
        for condition in dict.fromkeys(t.condition for t in trials):
            mine = [t for t in trials if t.condition == condition]
            if any(t.status in ("planned", "running") for t in mine):
                continue
            if required - self.store.answered(self.participant.id, condition):
                return condition
        return None

    def answer(self, questionnaire: str, values: Mapping[str, float]) -> None:
        """The tablet's answers for the condition that is due."""
        study, participant = self._need_study(), self._need_participant()
        condition = self.questionnaire_due()
        if condition is None:
            raise StudyRefusedError("no questionnaire is due")
        check_answers(study.plan, questionnaire, values)
        self.store.answer(participant.id, condition, questionnaire, values)

    # -- views ---------------------------------------------------------------------------------

    def tablet(self) -> dict[str, Any]:
        """What the operator's tablet shows: ``task`` (words, condition, screen, timer) while a
        trial runs or is next, or ``questionnaire`` when one is due; ``{}`` outside a study."""
        if self.study is None or self.participant is None:
            return {}
        plan = self.study.plan
        due = self.questionnaire_due()
        if due is not None:
            answered = self.store.answered(self.participant.id, due)
            return {
                "questionnaire": {
                    "condition": due,
                    "tlx": [asdict(s) for s in TLX_SCALES]
                    if plan.questionnaire.tlx and "tlx" not in answered
                    else [],
                    "pairs": [[a, TITLES[a], b, TITLES[b]] for a, b in TLX_PAIRS]
                    if plan.questionnaire.tlx_weighted and "tlx_pairs" not in answered
                    else [],
                    "questions": [q.model_dump() for q in plan.questionnaire.questions]
                    if "questions" not in answered
                    else [],
                }
            }
        trial = self.running() or self.store.next_trial(self.participant.id)
        if trial is None:
            return {"done": True}
        task = plan.task(trial.task)
        return {
            "task": {
                "trial": trial.id,
                "text": task.text,
                "condition": trial.condition,
                "screen": APPROACH_WORDS.get(trial.approach, trial.approach),
                "mode": trial.approach,
                "settings": self.store.settings_of(self.study.id, trial.condition),
                "repetition": trial.repetition,
                "repetitions": plan.study.repetitions,
                "running": trial.status == "running",
                "elapsed_s": None
                if trial.started_ms is None
                else self._now() - trial.started_ms / 1000.0,
            }
        }

    def state(self) -> dict[str, Any]:
        """What the supervisor's page shows."""
        study = self.study
        if study is None:
            return {"studies": self.store.studies(), "study": None}
        people = []
        for participant in self.store.participants(study.id):
            trials = self.store.trials(participant_id=participant.id)
            people.append(
                {
                    "code": participant.code,
                    "done": sum(t.status == "done" for t in trials),
                    "total": sum(t.status != "aborted" for t in trials),
                }
            )
        trials = (
            []
            if self.participant is None
            else self.store.trials(participant_id=self.participant.id)
        )
        judge = self._judge
        return {
            "studies": self.store.studies(),
            "study": {
                "name": study.name,
                "conditions": [c.name for c in study.plan.conditions],
                "tasks": [t.name for t in study.plan.tasks],
            },
            "participants": people,
            "participant": None if self.participant is None else self.participant.code,
            "trials": [
                {
                    "id": t.id,
                    "position": t.position,
                    "attempt": t.attempt,
                    "condition": t.condition,
                    "task": t.task,
                    "repetition": t.repetition,
                    "status": t.status,
                    "outcome": t.outcome,
                    "outcome_source": t.outcome_source,
                    "time_s": t.duration_s,
                }
                for t in trials
            ],
            "auto": None
            if judge is None or not judge.judged
            else {"met": judge.met, "missing": judge.missing},
            "tablet": self.tablet(),
        }
