"""Schemathesis against the real server and its own OpenAPI: generated inputs, valid and not, must
never produce a 5xx the schema does not document, nor an answer that breaks the schema.

The server is ``lcn serve`` in a subprocess with jobs left queued (``LCN_RUN_JOBS=false``), so
generated launch requests are validated and queued but never train. The live events stream is
left out (a queued run's stream stays open by design; ``test_api`` follows it to completion).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis.checks import not_a_server_error

from tests.serving import served_module

REPO = Path(__file__).resolve().parent.parent
TOKEN = "schema-token-0123456789abcdef"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
EXAMPLES = 40  # per operation


server = served_module("schema-data", TOKEN, run_jobs="false")


@pytest.fixture(scope="module")
def api_schema(server):
    schema = schemathesis.openapi.from_url(f"{server}/openapi.json", headers=AUTH)
    return schema.exclude(path_regex=r"/events$")


@schemathesis.check
def no_undocumented_server_error(ctx, response, case) -> None:
    """A 5xx only where the operation documents it (the rig's 503 while no rig is connected)."""
    if response.status_code >= 500 and str(response.status_code) not in case.operation.definition.raw.get(
        "responses", {}
    ):
        raise AssertionError(
            f"{case.method} {case.path} answered {response.status_code}: {response.text[:300]}"
        )


@pytest.mark.slow
def test_generated_requests_break_nothing(api_schema):
    """Every operation with valid (positive) and invalid (negative) inputs, through its Hypothesis
    strategy (Schemathesis's pytest loader does not run on pytest 9.2, so the operations are
    walked here); failures are collected, then reported together."""
    checks = [
        no_undocumented_server_error,
        schemathesis.checks.status_code_conformance,
        schemathesis.checks.content_type_conformance,
        schemathesis.checks.response_schema_conformance,
    ]
    failures, operations = [], 0
    for result, mode in itertools.product(list(api_schema.get_all_operations()), schemathesis.GenerationMode):
        operation = result.ok()
        operations += 1

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(
            max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), database=None
        )
        def exercise(case):
            case.call_and_validate(
                headers=AUTH, checks=checks, excluded_checks=[not_a_server_error], timeout=30
            )

        try:
            exercise()
        except Unsatisfiable:  # no parameter to make invalid (GET /health, POST /api/rig/arm, ...)
            assert mode is schemathesis.GenerationMode.NEGATIVE
        except (Exception, BaseExceptionGroup) as error:  # one operation's failure must not hide the others'
            failures.append(f"{mode.value}: {operation.method.upper()} {operation.path}: {str(error)[:1500]}")
    assert operations > 60
    assert not failures, "\n\n".join(failures)
