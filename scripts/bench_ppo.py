"""The driver of scripts/bench-ppo (run that: it makes the venvs and the build this expects).

Each measured process is a child of this one; its CPU time (user + system) and peak resident
memory come from `os.wait4`, its wall time from the clock around it. Returns are the mean of the
last 100 training episodes, as each implementation reports its episodes (our metrics.jsonl,
SB3's Monitor, CleanRL's printed `episodic_return`).
"""
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
OURS = ROOT / "target/release/jointppo"
PHYSICS = ROOT / "target/release/examples/bench_step"
MINIBATCH = ROOT / "target/release/examples/bench_minibatch"
SB3_PEER = ROOT / "scripts/sb3_ppo_peer.py"
RESULTS = ROOT / "docs/results/ppo-returns"
DOC = ROOT / "docs/benchmarks.md"
RETURN_ENVS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"]

# Published PPO figures at 1M steps, as printed (what each measures is under the table).
PUBLISHED = {
    "HalfCheetah": {"CleanRL v4": "1442.64 ± 46.03", "zoo v3": "5819.1 ± 663.5", "Tianshou v3": "5783.9 ± 1244.0"},
    "Hopper": {"CleanRL v4": "2382.86 ± 271.74", "zoo v3": "2410.4 ± 10.0", "Tianshou v3": "2609.3 ± 700.8"},
    "Walker2d": {"CleanRL v4": "2287.95 ± 571.78", "zoo v3": "3478.8 ± 821.7", "Tianshou v3": "3588.5 ± 756.6"},
    "Ant": {"zoo v3": "1327.2 ± 451.6", "Tianshou v3": "3258.4 ± 1079.3"},
    "Humanoid": {"CleanRL v4": "716.11 ± 49.08", "Tianshou v3": "787.1 ± 193.5"},
}
PUBLISHED_NOTES = [
    "Published: *CleanRL v4*: `ppo_continuous_action.py` with these settings, 3 seeds, mean ± std",
    "(cleanrl docs/benchmark/ppo_continuous_action.md, tag pr-424); no Ant run. *zoo v3*:",
    "rl-baselines3-zoo benchmark.md, SB3 PPO with the zoo's tuned hyperparameters, one trained agent,",
    "± over its deterministic evaluation episodes; no PPO Humanoid row. *Tianshou v3*:",
    "examples/mujoco/README.md, its tuned PPO, the best point of the 10-seed mean curve within 1M",
    "steps ± std over seeds (optimistic against a final return).",
]


def run(cmd, env=None, cwd=None):
    """Runs `cmd` to the end; returns (stdout, wall s, CPU s, peak RSS MiB)."""
    # The child writes into files, not pipes: its CPU time and peak memory come with its exit
    # status (`os.wait4`), and a pipe nobody reads meanwhile would stall a child that prints
    # more than the pipe holds (CleanRL prints a line per episode).
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        started = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env={**os.environ, **(env or {})}, cwd=cwd)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - started
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        out, err = out.read().decode(), err.read().decode()
    if proc.returncode != 0:
        sys.exit(f"bench-ppo: {' '.join(map(str, cmd))} failed ({proc.returncode}):\n{err[-4000:]}")
    return out, wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def last_100(returns):
    tail = returns[-100:]
    return sum(tail) / len(tail) if tail else float("nan")


def ours_returns(metrics):
    """Episode returns from metrics.jsonl: each update's mean, weighted by its episodes."""
    # A line per update: the running episode count and the mean return of the episodes that
    # ended since the last line.
    returns, seen = [], 0
    for line in metrics.read_text().splitlines():
        row = json.loads(line)
        total, mean = row["episodes"], row["episodic_return_mean"]
        if total > seen and mean is not None:
            returns += [mean] * (total - seen)
        seen = max(seen, total)
    return returns


def train_ours(env_id, steps, seed):
    with tempfile.TemporaryDirectory() as tmp:
        out, wall, cpu, rss = run([OURS, "train", "--env", env_id, "--steps", str(steps), "--seed", str(seed),
                                   "--out", f"{tmp}/run", "--quiet"])
        ret = last_100(ours_returns(pathlib.Path(tmp) / "run" / "metrics.jsonl"))
    return dict(who="ours", env=env_id, steps=steps, seed=seed, wall_s=wall, cpu_s=cpu, rss_mib=rss, ret=ret)


def train_sb3(env_id, steps, seed):
    with tempfile.TemporaryDirectory() as tmp:
        _, wall, cpu, rss = run([os.environ["JOINTPPO_SB3_PYTHON"], SB3_PEER, "--env", env_id, "--steps", str(steps),
                                 "--seed", str(seed), "--out", f"{tmp}/r.json"])
        result = json.loads(pathlib.Path(f"{tmp}/r.json").read_text())
    return dict(who="sb3", env=env_id, steps=steps, seed=seed, wall_s=wall, cpu_s=cpu, rss_mib=rss,
                ret=result["return_last100_mean"])


def train_cleanrl(env_id, steps, seed):
    python = pathlib.Path(os.environ["JOINTPPO_CLEANRL_PYTHON"])
    script = python.parent.parent / "ppo_continuous_action.py"
    with tempfile.TemporaryDirectory() as tmp:
        out, wall, cpu, rss = run([python, script, "--env-id", env_id, "--total-timesteps", str(steps),
                                   "--seed", str(seed), "--cuda", "False"],
                                  env={"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}, cwd=tmp)
    returns = [float(m) for m in re.findall(r"episodic_return=\[?([-0-9.e+]+)", out)]
    return dict(who="cleanrl", env=env_id, steps=steps, seed=seed, wall_s=wall, cpu_s=cpu, rss_mib=rss,
                ret=last_100(returns))


def raw_physics(env_id, steps):
    out, *_ = run([PHYSICS, "--envs", env_id, "--steps", str(steps), "--rounds", "1", "--no-vec"])
    sps = json.loads(out.strip().splitlines()[-1])["raw_sps"]
    return steps / sps


def update_floor(env_id):
    """`bench_minibatch`: an update's forwards and backwards against a rollout's raw physics,
    measured and with the products at the core's multiply-add peak."""
    out, *_ = run([MINIBATCH, "--env", env_id, "--updates", "20"])
    return json.loads(out.strip().splitlines()[-1])


def machine():
    cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    mem = int(next(l.split()[1] for l in open("/proc/meminfo") if l.startswith("MemTotal"))) / 1048576
    load = " ".join(open("/proc/loadavg").read().split()[:3])
    return f"{cpu}, {os.cpu_count()} cores, {mem:.0f} GiB; load average at the start {load}"


def commit():
    """The checkout's commit, with `+` when it has changes: what the numbers were made with."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()
    return head + ("+" if dirty else "")


def write_section(name, text):
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{text}{end}"
    doc = DOC.read_text()
    if begin in doc:
        doc = re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: block, doc, flags=re.S)
    else:
        doc = doc.rstrip("\n") + "\n\n" + block + "\n"
    DOC.write_text(doc)
    print(text)
    print(f"(written to {DOC.relative_to(ROOT)})", file=sys.stderr)


def versions():
    sb3 = subprocess.run([os.environ["JOINTPPO_SB3_PYTHON"], "-c",
                          "import stable_baselines3, torch, gymnasium; "
                          "print(f'SB3 {stable_baselines3.__version__}, torch {torch.__version__}, Gymnasium {gymnasium.__version__}')"],
                         capture_output=True, text=True, check=True).stdout.strip()
    return sb3


def speed(args):
    steps, seed = int(args.get("--steps", 1_000_000)), int(args.get("--seed", 1))
    env_id = "HalfCheetah-v4"
    header = f"`scripts/bench-ppo speed --steps {steps} --seed {seed}` ({time.strftime('%Y-%m-%d')}); {machine()}"
    print(f"bench-ppo: raw physics, {steps} steps", file=sys.stderr)
    physics = raw_physics(env_id, steps)
    floor = update_floor(env_id)
    rows = []
    for who, train in [("jointppo", train_ours), ("Stable-Baselines3", train_sb3), ("CleanRL", train_cleanrl)]:
        print(f"bench-ppo: {who}, {steps} steps", file=sys.stderr)
        rows.append((who, train(env_id, steps, seed)))
    ours = rows[0][1]
    lines = [
        "## PPO against the raw physics, Stable-Baselines3 and CleanRL (HalfCheetah-v4)", "",
        f"{header}; {versions()}; CleanRL 1.2.0's `ppo_continuous_action.py` on Gymnasium 0.28.1,"
        " MuJoCo 2.3.3.", "",
        "One after the other in one run, one thread each (SB3 `torch.set_num_threads(1)`, CleanRL",
        "`OMP_NUM_THREADS=1`), CleanRL's default continuous settings on every side (1 env, 2048",
        "steps, 32 minibatches of 64, 10 epochs, lr 3e-4 annealed, 64-64 tanh actor and critic,",
        "observation and reward normalisation). CPU time is user + system of the process;",
        "*raw physics* is `mj_step` x frame skip on the same model for the same number of steps",
        "(random actions, `bench_step`'s raw loop), the least any PPO on this env can spend.",
        "Return: mean of the last 100 training episodes.", "",
        "| | CPU s | wall s | CPU / ours | wall / ours | CPU / raw physics | return | peak RSS MiB |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        f"| raw physics | {physics:.1f} | | | | 1.00 | | |",
    ]
    for who, r in rows:
        lines.append(f"| {who} | {r['cpu_s']:.1f} | {r['wall_s']:.1f} | {r['cpu_s'] / ours['cpu_s']:.2f} | "
                     f"{r['wall_s'] / ours['wall_s']:.2f} | {r['cpu_s'] / physics:.2f} | {r['ret']:.1f} | {r['rss_mib']:.0f} |")
    lines += [
        "",
        "Where our time beside the physics goes, from `bench_minibatch` (the same machine, just after",
        "the raw physics; an update and a rollout's raw physics in alternating stretches of one",
        "process): one update's 320 minibatch forwards and backwards alone cost",
        f"**{floor['update_over_physics']:.2f}x** the raw physics of the 2048-step rollout it learns from.",
        f"They do their products' arithmetic at {floor['gflops']:.1f} GFLOP/s (the products' operations over",
        f"the whole forward and backward's time), {100 * floor['share_of_peak']:.0f}% of this core's measured",
        f"multiply-add peak of {floor['peak_gflops']:.1f} GFLOP/s ({floor['peak_lanes']}-lane vectors); at 100%",
        f"of that peak the products alone would cost {floor['products_at_peak_over_physics']:.2f}x the physics.",
        "A run at 1.5x the physics has 0.5x for all that is not physics: these products, the",
        "activations, the loss, Adam, acting and the rollout's own bookkeeping.",
    ]
    write_section("mujoco-ppo", "\n".join(lines) + "\n")


def returns(args):
    steps = int(args.get("--steps", 1_000_000))
    seeds = [int(s) for s in args.get("--seeds", "1 2 3 4 5").split()]
    envs = args.get("--envs", " ".join(RETURN_ENVS)).split()
    who = args.get("--who", "ours sb3").split()
    RESULTS.mkdir(parents=True, exist_ok=True)
    trainers = {"ours": train_ours, "sb3": train_sb3}
    for seed in seeds:
        for env_id in envs:
            for w in who:
                path = RESULTS / f"{w}-{env_id}-seed{seed}-{steps}.json"
                if path.exists():
                    continue
                print(f"bench-ppo: {w} {env_id} seed {seed}, {steps} steps", file=sys.stderr)
                # Taken before the run, which is what `machine`'s "at the start" and the commit say.
                started = dict(date=time.strftime("%Y-%m-%d"), machine=machine(), commit=commit())
                result = trainers[w](env_id, steps, seed)
                result.update(started)
                path.write_text(json.dumps(result, indent=1) + "\n")
    write_section("mujoco-ppo-returns", returns_table(steps))


def returns_table(steps):
    kept = [json.loads(p.read_text()) for p in sorted(RESULTS.glob(f"*-{steps}.json"))]
    envs = [e for e in RETURN_ENVS if any(r["env"] == e for r in kept)]

    def cell(env_id, who):
        rets = [r["ret"] for r in kept if r["env"] == env_id and r["who"] == who]
        rets.sort()
        if not rets:
            return "", ""
        spread = f" ± {statistics.stdev(rets):.0f}" if len(rets) > 1 else ""
        return f"{statistics.mean(rets):.0f}{spread} ({len(rets)})", ", ".join(f"{x:.0f}" for x in rets)

    lines = [
        f"## PPO returns at {steps:,} steps, Gymnasium v5: jointppo and Stable-Baselines3", "",
        "`scripts/bench-ppo returns` (each run kept in `docs/results/ppo-returns/`, with its date and",
        "machine). CleanRL's default continuous settings on both sides; return: mean of the last 100",
        "training episodes; mean ± standard deviation over seeds (how many in brackets), then each seed's, lowest first.",
        "Published figures beside them are other setups (env versions, seeds, SB3's are tuned), for scale.", "",
        "| env | jointppo | SB3 (same seeds) | jointppo per seed | SB3 per seed | published |",
        "|---|---:|---:|---|---|---|",
    ]
    for env_id in envs:
        (o, o_seeds), (s, s_seeds) = cell(env_id, "ours"), cell(env_id, "sb3")
        published = "; ".join(f"{k}: {v}" for k, v in PUBLISHED.get(env_id.split("-")[0], {}).items())
        lines.append(f"| {env_id} | {o} | {s} | {o_seeds} | {s_seeds} | {published} |")
    return "\n".join(lines + [""] + PUBLISHED_NOTES) + "\n"


def main():
    mode, rest = sys.argv[1], sys.argv[2:]
    if len(rest) % 2:
        sys.exit(f"bench-ppo: options take a value each: {rest}")
    args = dict(zip(rest[::2], rest[1::2]))
    known = {"speed": {"--steps", "--seed"}, "returns": {"--steps", "--seeds", "--envs", "--who"}}[mode]
    if unknown := set(args) - known:
        sys.exit(f"bench-ppo {mode}: unknown option(s) {sorted(unknown)}; known: {sorted(known)}")
    {"speed": speed, "returns": returns}[mode](args)


if __name__ == "__main__":
    main()
