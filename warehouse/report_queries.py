"""Every query the HTML report runs, by name, on one read-only connection (opening one per query costs tens of
ms each). Rows come back as tuples in the column order each docstring gives; curves and choices as DataFrames."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import duckdb
import pandas as pd

from warehouse.connect import Warehouse
from warehouse.experiments import experiment_rows

# One view per valid object that has a view, one per category first (rank), as the contact sheet shows them.
_RANKED_OBJECTS = ("SELECT o.*, row_number() OVER (PARTITION BY coalesce(o.category, '') ORDER BY o.dataset, o.name)"
                   " AS rank FROM objects o")


class ReportQueries:
    """The report's read queries on one open connection."""

    def __init__(self, con: duckdb.DuckDBPyConnection, path: Path) -> None:
        self.con, self.path = con, path

    def _rows(self, sql: str, params: Sequence | None = None) -> list[tuple]:
        return self.con.execute(sql, params or []).fetchall()

    # ---------------------------------------------------------------- dataset

    def stage_rows(self) -> list[tuple]:
        """(dataset, source, objects, invalid, views, reconstructions, failed reconstructions, scores, features)."""
        return self._rows("SELECT s.dataset, d.source, s.objects, s.invalid_objects, s.views, s.reconstructions,"
                          " s.failed_reconstructions, s.scores, s.features FROM stage_counts s"
                          " JOIN datasets d USING (dataset)")

    def has_objects(self) -> bool:
        return bool(self._rows("SELECT 1 FROM objects LIMIT 1"))

    def objects_per_category(self) -> list[tuple]:
        """(dataset, category or '(none)', valid objects, invalid objects)."""
        return self._rows("SELECT dataset, coalesce(category, '(none)'), count(*) FILTER (WHERE valid),"
                          " count(*) FILTER (WHERE NOT valid) FROM objects GROUP BY ALL ORDER BY 1, 2")

    def views_per_protocol(self) -> list[tuple]:
        """(dataset, protocol, lighting, views, objects, 'W×H, ...' image sizes)."""
        return self._rows("SELECT o.dataset, v.protocol, v.lighting, count(*), count(DISTINCT v.object_id),"
                          " string_agg(DISTINCT v.width || '×' || v.height, ', ')"
                          " FROM views v JOIN objects o USING (object_id)"
                          " GROUP BY ALL ORDER BY 1, 2, 3")

    def invalid_objects(self) -> list[tuple]:
        """(dataset, name, reason)."""
        return self._rows("SELECT dataset, name, error FROM invalid_objects")

    def sheet_objects(self, limit: int) -> list[tuple]:
        """(object_id, name, mesh_uri, texture_uri, units) of valid objects with a view, one per category first."""
        return self._rows(
            f"SELECT object_id, name, mesh_uri, texture_uri, units FROM ({_RANKED_OBJECTS} WHERE o.valid AND EXISTS"
            " (SELECT 1 FROM views v WHERE v.object_id = o.object_id)) ORDER BY rank, category NULLS LAST, name"
            " LIMIT ?", [limit])

    def sheet_view(self, object_id: str) -> tuple:
        """(view_id, elevation, azimuth, width, height, K, cam_to_world, image_uri, camera_uri, distance) of the
        object's view the sheet shows: flash first, elevation nearest 45°."""
        return self._rows(
            "SELECT view_id, elevation, azimuth, width, height, K, cam_to_world, image_uri, camera_uri, distance"
            " FROM views WHERE object_id = ? ORDER BY lighting <> 'flash', abs(coalesce(elevation, 45) - 45),"
            " azimuth, view_id LIMIT 1", [object_id])[0]

    def sheet_reconstructions(self, view_id: str, object_id: str) -> list[tuple]:
        """(model, status, mesh_uri, registration transform, registration params) of the current models'
        reconstructions of this view (or of its object, for view-invariant models), latest registration."""
        return self._rows(
            "SELECT r.model, r.status, r.mesh_uri, g.transform, g.params FROM reconstructions r"
            " JOIN current_models m ON m.model = r.model AND m.model_version = r.model_version"
            " LEFT JOIN (SELECT * FROM registrations QUALIFY row_number() OVER"
            "   (PARTITION BY recon_id ORDER BY created_at DESC, method_version DESC) = 1) g USING (recon_id)"
            " WHERE r.view_id = ? OR (r.view_id IS NULL AND r.object_id = ?)", [view_id, object_id])

    # ---------------------------------------------------------------- models

    def current_models(self) -> list[tuple]:
        """(model, kind), viewpoint-dependent models first."""
        return self._rows("SELECT model, kind FROM current_models ORDER BY kind <> 'viewpoint_dependent', model")

    def model_costs(self) -> list[tuple]:
        """(model, version, kind, declared costs, median wall s, median peak MB, runs, failures)."""
        return self._rows("SELECT model, model_version, kind, declared_costs, median_wall_s, median_peak_mem_mb,"
                          " runs, failures FROM model_costs")

    def model_sheet_views(self) -> list[tuple]:
        """(view_id, object_id, name, elevation, width, height, K, cam_to_world, image_uri, camera_uri, distance,
        mesh_uri, texture_uri, units) of every rendered view with a camera, objects one per category first."""
        return self._rows(
            "SELECT v.view_id, v.object_id, o.name, v.elevation, v.width, v.height, v.K, v.cam_to_world, v.image_uri,"
            f" v.camera_uri, v.distance, o.mesh_uri, o.texture_uri, o.units FROM ({_RANKED_OBJECTS} WHERE o.valid"
            " AND o.mesh_uri IS NOT NULL) o JOIN views v USING (object_id) WHERE v.K IS NOT NULL AND v.image_uri IS NOT"
            " NULL AND v.elevation IS NOT NULL ORDER BY o.rank, o.category NULLS LAST, o.name, v.lighting <> 'flash',"
            " v.elevation, v.azimuth, v.view_id")

    def score_stats(self) -> list[tuple]:
        """(model, metric, direction, mean, median) over the current-version reconstructions' scores."""
        return self._rows(
            "SELECT r.model, s.metric, x.direction, avg(s.value), median(s.value)"
            " FROM scores s JOIN reconstructions r USING (recon_id)"
            " JOIN current_models m ON m.model = r.model AND m.model_version = r.model_version"
            " JOIN current_metrics x ON x.metric = s.metric AND x.metric_version = s.metric_version"
            " GROUP BY ALL ORDER BY s.metric, r.model")

    # ---------------------------------------------------------------- evaluation runs

    def evaluation_run(self, run_id: str) -> list[tuple]:
        """[(run_id, dataset, metric, params, created_at)] of one run, or []."""
        return self._rows("SELECT run_id, dataset, metric, params, created_at::VARCHAR FROM evaluation_runs"
                          " WHERE run_id = ?", [run_id])

    def recent_run_ids(self, limit: int = 10) -> list[str]:
        return [r[0] for r in self._rows("SELECT run_id FROM evaluation_runs ORDER BY created_at DESC LIMIT ?",
                                         [limit])]

    def latest_runs(self) -> list[tuple]:
        """(run_id, dataset, metric, params, created_at) of the latest run per (dataset, metric)."""
        return self._rows("SELECT run_id, dataset, metric, params, created_at::VARCHAR FROM evaluation_runs QUALIFY"
                          " row_number() OVER (PARTITION BY dataset, metric ORDER BY created_at DESC, run_id DESC) = 1"
                          " ORDER BY metric, dataset")

    def regret_rows(self, run_id: str) -> list[tuple]:
        """(router, seed, subspace, regret, extras) of the run's C0 / C / C_dep rows, by seed."""
        return self._rows("SELECT router, seed, subspace, regret, extras FROM evaluations WHERE run_id = ?"
                          " AND subspace IN ('c0', 'c', 'c_dep') AND regret IS NOT NULL ORDER BY seed", [run_id])

    def seed_count(self, run_id: str) -> int:
        return self._rows("SELECT count(DISTINCT seed) FROM evaluations WHERE run_id = ?", [run_id])[0][0]

    def mean_curves(self, run_id: str) -> pd.DataFrame:
        """router, family, i, cost, utility: the mean over seeds of each deferral curve's λ-th point."""
        return self.con.execute(
            "SELECT router, family, i, avg(c) AS cost, avg(u) AS utility FROM (SELECT router, family,"
            " unnest(cost) AS c, unnest(utility) AS u, unnest(range(len(cost))) AS i FROM evaluation_curves"
            " WHERE run_id = ?) GROUP BY ALL ORDER BY router, family, i", [run_id]).df()

    def aiq_rows(self, run_id: str) -> list[tuple]:
        """(router, seed, family, aiq, extras) of the run's deferral-family rows, by seed."""
        return self._rows("SELECT router, seed, subspace, aiq, extras FROM evaluations WHERE run_id = ?"
                          " AND subspace NOT IN ('c0', 'c', 'c_dep') ORDER BY seed", [run_id])

    def choices(self, run_id: str) -> pd.DataFrame:
        """router, seed, chosen, best, category, elevation of every test view's choice in the run."""
        return self.con.execute(
            "SELECT c.router, c.seed, c.chosen, c.best, coalesce(o.category, '(none)') AS category, v.elevation"
            " FROM evaluation_choices c JOIN views v USING (view_id) JOIN objects o USING (object_id)"
            " WHERE c.run_id = ? ORDER BY c.router, c.seed, c.view_id", [run_id]).df()

    # ---------------------------------------------------------------- appendix analyses (scout experiment)

    def experiment_runs(self) -> list[dict]:
        """{run_id, analysis, dataset, metric, params, created_at} of every experiment run, oldest first."""
        names = ("run_id", "analysis", "dataset", "metric", "params", "created_at")
        return [dict(zip(names, r)) for r in self._rows(
            "SELECT run_id, analysis, dataset, metric, params, created_at::VARCHAR FROM experiment_runs"
            " ORDER BY created_at, run_id")]

    def experiment_rows(self, run_id: str, analysis: str, metric: str) -> list[dict]:
        """Every stored seed's rows of one experiment run, as its per-seed function returns them."""
        return experiment_rows(self.con, run_id, analysis, metric)

    # ---------------------------------------------------------------- state

    def table_digests(self) -> list[tuple]:
        """(table, row count, order-free hash of its rows) of every base table: equal digests, equal data."""
        tables = [t for (t,) in self._rows("SELECT table_name FROM information_schema.tables WHERE"
                                           " table_type = 'BASE TABLE' AND table_schema = 'main' ORDER BY 1")]
        return [(t, *self._rows(f'SELECT count(*), bit_xor(hash(t)) FROM "{t}" t')[0]) for t in tables]

    def schema_version(self) -> int:
        return self._rows("SELECT max(version) FROM schema_migrations")[0][0]


@contextmanager
def report_queries(wh: Warehouse) -> Iterator[ReportQueries]:
    """The report's queries on one read-only connection, closed afterwards."""
    with wh.connect(read_only=True) as con:
        yield ReportQueries(con, wh.path)
