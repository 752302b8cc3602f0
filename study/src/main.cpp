// study: design files -> cases -> mpirun sph -> SQLite -> design tables and plots.
// Exit codes: 0 success, 1 a case failed or an internal error,
// 2 bad input (one line naming the key, the value and what was expected), 130 interrupted.
#include <unistd.h>

#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "error.hpp"
#include "report.hpp"
#include "study.hpp"

int main(int argc, char** argv) {
  CLI::App app{"study: parametric design studies of debris-flow baffles and check dams on sph"};
  app.require_subcommand(1);
  std::string db = "results/results.db";
  std::string design_name, study_name, sql, format = "table", out_dir = "reports";
  bool partial = false;
  study::RunOptions ro;
  study::Tools tools{STUDY_SPH_BINARY, STUDY_MPIRUN, STUDY_SOURCE_DIR};

  app.add_flag_callback(
      "--version",
      [&] {
        study::cmd_version(tools, db);
        throw CLI::Success();
      },
      "print this study's version and the engine versions that results/results.db records");
  const auto add_db = [&](CLI::App* c) { c->add_option("--db", db, "SQLite database (default results/results.db)"); };
  auto* run = app.add_subcommand("run", "expand a design into cases and run the pending ones");
  run->add_option("design", design_name,
                 "design file, or a name in designs/ of the current folder, of the nearest folder above it "
                 "that holds designs/, or of the source tree")
      ->required();
  add_db(run);
  run->add_option("--jobs,-j", ro.jobs, "cases at a time (default: the design's [run] jobs)")->check(CLI::PositiveNumber);
  run->add_option("--ranks,-r", ro.ranks, "MPI ranks per case (default: the design's [run] ranks)")->check(CLI::PositiveNumber);
  run->add_option("--threads", ro.threads, "threads per rank (default: sph's choice)")->check(CLI::PositiveNumber);
  run->add_flag("--dry-run", ro.dry_run, "print the cases with sph check's model, particles and time; run nothing");
  run->add_flag("--force", ro.force, "rerun cases that are already done");
  run->add_flag("--retry-failed", ro.retry_failed, "rerun cases whose last run failed (one stopped by SIGTERM, the timeout or Ctrl-C goes on from its checkpoint)");
  run->add_flag("--oversubscribe", ro.oversubscribe, "allow jobs x ranks above the core count");
  run->add_option("--launcher", ro.launcher, "local (a job pool here) or slurm (an sbatch job array)");
  run->add_flag("--kill-stale", ro.kill_stale,
                "stop (SIGTERM: a checkpoint) the engines left running by a study that died, and go on from "
                "their checkpoints; without it such an engine is waited for and its run recorded");
  auto* die = run->add_flag("--engines-die-with-study,!--engines-outlive-study", ro.engines_die_with_study,
                "an engine gets SIGTERM (and writes its checkpoint) when this study dies (kill -9, a dropped "
                "terminal); with --engines-outlive-study it finishes its case and the next `study run` records "
                "it. Default: die when stdin and stderr are a terminal, outlive otherwise (nohup, batch jobs)");
  run->add_option("--sph", tools.sph, "the sph executable");
  bool no_submit = false;
  run->add_flag("--no-submit", no_submit, "slurm: write the script, do not call sbatch");

  auto* collect = app.add_subcommand("collect", "ingest the finished cases of submitted Slurm jobs");
  collect->add_option("study", study_name, "only this study");
  add_db(collect);
  auto* status = app.add_subcommand("status", "cases done, failed, running and pending per study");
  status->add_option("study", study_name, "one study, case by case");
  add_db(status);
  auto* query = app.add_subcommand("query", "run SQL on an existing database");
  query->add_option("sql", sql, "an SQL statement, e.g. 'select * from v_baffle_height'")->required();
  query->add_option("--format", format, "table, csv or json")->check(CLI::IsMember({"table", "csv", "json"}));
  add_db(query);
  auto* report = app.add_subcommand("report", "write reports/STUDY.md, STUDY.csv and plots from the database");
  report->add_option("design", design_name, "design file, a name in designs/ (as for run), or a study name")->required();
  report->add_option("--out", out_dir, "output folder (default reports/)");
  report->add_flag("--partial", partial, "an interim report: also show cases with replica 0 done but not every replica");
  add_db(report);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "study: %s (see study --help)\n", e.what());
    return 2;
  }

  if (die->count() == 0)
    ro.engines_die_with_study = isatty(STDIN_FILENO) && isatty(STDERR_FILENO);

  try {
    ro.db = db;
    ro.submit = !no_submit;
    if (run->parsed())
      return study::cmd_run(study::load_design(study::find_design(design_name, tools.source_dir)), ro, tools);
    if (collect->parsed()) return study::cmd_collect(db, study_name);
    if (status->parsed()) return study::cmd_status(db, study_name);
    if (query->parsed()) return study::cmd_query(db, sql, format);
    return study::cmd_report(db, design_name, out_dir, tools.source_dir, partial);
  } catch (const study::DesignError& e) {
    std::fprintf(stderr, "study: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "study: error: %s\n", e.what());
    return 1;
  }
}
