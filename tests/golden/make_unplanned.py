"""Regenerate tests/golden/unplanned.json: the service's answers to requests WITHOUT `plan`,
byte for byte (the file was generated from main before the plan fixes, commit ba83328; motion
plans must never change them). Run with the code to freeze on the path:

    PYTHONPATH=<checkout> python tests/golden/make_unplanned.py > tests/golden/unplanned.json
"""

from __future__ import annotations

import json
import os

os.environ.setdefault("FEASIBILITY_WAIT_FOR_MODEL", "1")

REQUESTS = [
    ("/feasible/point-to-point", {"points": [[3.5, 8.0], [8.0, 3.0]]}),
    ("/feasible/point-to-point", {"points": [[3.5, 8.0], [3.5, 8.0], [8.0, 3.0], [4.0, 10.0]]}),
    ("/feasible/point-to-point", {"points": [[3.5, 8.0]]}),
    ("/feasible/point-to-point", {"points": [[3.5, 8.0], [3.500000000001, 8.0]]}),
    ("/feasible/point-to-point", {"points": [[3.5, 8.0], [12.0, 8.0]]}),
    ("/feasible/point-to-point", {"points": [[3.0, 9.0], [4.0, 10.0], [5.0, 9.5]], "start": {"joints": [0.6, 2.5]}}),
    ("/feasible/continuous", {"curve": {"type": "segment", "start": [3.0, 9.0], "end": [5.0, 10.0]}}),
    ("/feasible/continuous", {"curve": {"type": "segment", "start": [3.5, 8.0], "end": [8.0, 3.0]}}),
    ("/feasible/continuous", {"curve": {"type": "arc", "center": [6, 10], "radius": 1.5, "start_angle": 0,
                                        "end_angle": 3.1}, "samples": 21}),
]


def main() -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    out = []
    with TestClient(create_app(Settings(cache_dir=None, resolution=9))) as client:
        for route, body in REQUESTS:
            r = client.post(route, json=body)
            out.append({"route": route, "body": body, "status": r.status_code, "response": r.content.decode()})
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
