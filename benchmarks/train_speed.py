"""Training speed of DiscreteSAC with the paper's extractor on this CPU, and where the time goes.

Measures, at batch 64 on Map 1:
  * gradient steps/s of DiscreteSAC.train() with the paper extractor ("full" attention) and the fast variant
    ("pooled"), history 1 and 4;
  * the same networks doing the same passes in a bare PyTorch loop, and the overhead ratio
    DiscreteSAC / bare loop (target <= 1.15);
  * env steps/s of a full learn() (collection + one update per step, train_freq=1);
  * peak resident memory of a run that collects 50 000 transitions (target < 1 GB), in a subprocess;
  * latency of predict() on one observation (target < 5 ms);
  * a torch.profiler breakdown of one configuration's update.

Usage: python benchmarks/train_speed.py [--steps 30] [--threads 2]
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time

import torch as th

from _common import write_results
from sb3_ecpp import DiscreteSAC
from sb3_ecpp.discrete_sac.discrete_sac import soft_state_value, soft_td_target
from sb3_ecpp.envs import EnergyCoverageEnv, FrameHistory

BATCH = 64


def make_env(history: int):
    env = EnergyCoverageEnv(map="map1")
    return FrameHistory(env, history) if history > 1 else env


def make_model(attention: str, history: int, **kwargs) -> DiscreteSAC:
    policy_kwargs = dict(features_extractor_kwargs=dict(attention=attention, history=history))
    return DiscreteSAC("CnnPolicy", make_env(history), batch_size=BATCH, learning_starts=500, use_masking=True,
                       policy_kwargs=policy_kwargs, seed=0, **kwargs)


def filled_model(attention: str, history: int) -> DiscreteSAC:
    model = make_model(attention, history, train_freq=10_000)  # collect only
    model.learn(600)
    return model


def time_train(model: DiscreteSAC, steps: int) -> float:
    model.train(gradient_steps=3, batch_size=BATCH)  # warm-up
    start = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=BATCH)
    return steps / (time.perf_counter() - start)


def time_bare_loop(model: DiscreteSAC, steps: int) -> float:
    """The same forward/backward passes on the same networks, with tensors already in memory."""
    actor, critic, target = model.actor, model.critic, model.critic_target
    data = model.replay_buffer.sample(BATCH)
    log_alpha = th.zeros(1, requires_grad=True)
    alpha_optimizer = th.optim.Adam([log_alpha], lr=3e-4)

    def step() -> None:
        probs, log_probs = actor.action_probs(data.observations, data.action_masks)
        alpha = log_alpha.exp().detach()
        alpha_loss = (log_alpha * (-(probs * log_probs).sum(1, keepdim=True) - 0.35).detach()).mean()
        alpha_optimizer.zero_grad()
        alpha_loss.backward()
        alpha_optimizer.step()
        with th.no_grad():
            next_probs, next_log_probs = actor.action_probs(data.next_observations, data.next_action_masks)
            next_q = th.min(th.stack(target(data.next_observations)), dim=0).values
            y = soft_td_target(data.rewards, data.dones, 0.98, soft_state_value(next_probs, next_log_probs, next_q, alpha))
        q_all = critic(data.observations)
        loss = 0.5 * sum(((q.gather(1, data.actions.long()) - y) ** 2).mean() for q in q_all)
        critic.optimizer.zero_grad()
        loss.backward()
        critic.optimizer.step()
        with th.no_grad():
            q = th.min(th.stack(critic(data.observations)), dim=0).values
        actor_loss = (probs * (alpha * log_probs - q)).sum(1).mean()
        actor.optimizer.zero_grad()
        actor_loss.backward()
        actor.optimizer.step()
        with th.no_grad():
            for p, tp in zip(critic.parameters(), target.parameters()):
                tp.mul_(1 - 0.005).add_(p, alpha=0.005)

    for _ in range(3):
        step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - start)


def learn_env_steps_per_s(attention: str, history: int, steps: int) -> float:
    model = make_model(attention, history, train_freq=1, gradient_steps=1)
    model.learn(500)  # warm-up: fill to learning_starts
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def predict_latency_ms(attention: str, history: int, n: int = 200) -> float:
    model = make_model(attention, history)
    obs, _ = make_env(history).reset(seed=0)
    model.predict(obs, deterministic=True)
    start = time.perf_counter()
    for _ in range(n):
        model.predict(obs, deterministic=True)
    return 1000 * (time.perf_counter() - start) / n


def profile(model: DiscreteSAC, steps: int = 5) -> str:
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        model.train(gradient_steps=steps, batch_size=BATCH)
    return prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=12)


def memory_child(spec: str) -> None:
    """Collect 50 000 transitions (with sparse updates) and print the peak RSS in MB; spec: attention[+fp16]."""
    attention, _, compressed = spec.partition("+")
    model = make_model(attention, 1, buffer_size=50_000, train_freq=5_000, gradient_steps=5,
                       replay_buffer_kwargs={"compress_observations": bool(compressed)})
    model.learn(50_000)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def peak_rss_mb(spec: str, threads: int) -> float:
    out = subprocess.run([sys.executable, __file__, "--memory-child", spec, "--threads", str(threads)],
                         capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def memory_table(threads: int) -> None:
    rows = []
    for spec in ("full", "full+fp16", "pooled", "pooled+fp16"):
        attention, _, compressed = spec.partition("+")
        peak = peak_rss_mb(spec, threads)
        rows.append({"extractor": attention, "buffer_observations": "float16" if compressed else "float32",
                     "peak_rss_MB": f"{peak:.0f}"})
        print(rows[-1], flush=True)
    notes = ("A process that collects 50 000 transitions of Map 1 (5 planes of 15x15 per observation) into a "
             "50 000-transition MaskableReplayBuffer, with 5 gradient steps every 5 000 steps; peak resident set "
             "size from getrusage. Target: under 1 GB. float16 storage: "
             "`replay_buffer_kwargs=dict(compress_observations=True)`.")
    print(write_results("train_memory", "Peak memory of a 50 000-transition DiscreteSAC run", rows,
                        ["extractor", "buffer_observations", "peak_rss_MB"], notes))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30, help="gradient steps per timing (default 30)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2, the cores here)")
    parser.add_argument("--memory-child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--memory-only", action="store_true",
                        help="only the peak-memory runs (plain and float16 buffer), to results/train_memory.md")
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    if args.memory_child:
        memory_child(args.memory_child)
        return
    if args.memory_only:
        memory_table(args.threads)
        return
    rows = []
    profiles = {}
    for attention in ("full", "pooled"):
        for history in (1, 4):
            model = filled_model(attention, history)
            sac = time_train(model, args.steps)
            bare = time_bare_loop(model, args.steps)
            if history == 1:
                profiles[attention] = profile(model)
            env_rate = learn_env_steps_per_s(attention, history, 3 * args.steps)
            latency = predict_latency_ms(attention, history)
            row = {
                "extractor": f"paper ({attention} attention)" if attention == "full" else "fast (pooled attention)",
                "history": history, "grad_steps_per_s": f"{sac:.1f}", "ms_per_grad_step": f"{1000 / sac:.0f}",
                "bare_loop_steps_per_s": f"{bare:.1f}", "overhead_ratio": f"{bare / sac:.2f}",
                "learn_env_steps_per_s": f"{env_rate:.1f}", "predict_ms": f"{latency:.2f}",
            }
            print(row, flush=True)
            rows.append(row)
    for attention in ("full", "pooled"):
        peak = peak_rss_mb(attention, args.threads)
        for row in rows:
            if row["history"] == 1 and attention in row["extractor"]:
                row["peak_rss_50k_run_MB"] = f"{peak:.0f}"
        print(attention, "peak RSS MB", peak, flush=True)
    columns = ["extractor", "history", "grad_steps_per_s", "ms_per_grad_step", "bare_loop_steps_per_s",
               "overhead_ratio", "learn_env_steps_per_s", "predict_ms", "peak_rss_50k_run_MB"]
    notes = (
        f"Batch {BATCH}, Map 1, energy observation (5 planes per frame), DiscreteSAC with masks, two critics, "
        f"separate actor and critic extractors, torch on {args.threads} threads. `overhead_ratio` = time of "
        "DiscreteSAC.train() / time of a bare PyTorch loop doing the same passes on the same networks with the "
        "batch already in memory (target <= 1.15). `learn_env_steps_per_s`: learn() at train_freq=1, one gradient "
        "step per env step. Peak RSS: a separate process that collects 50 000 transitions into a 50 000 buffer "
        "(target < 1 GB). `predict_ms`: one observation, deterministic.\n\n"
        "## Where the time goes (torch.profiler, 5 updates, history 1)\n\n"
        + "\n\n".join(f"### {k} attention\n\n```\n{v}\n```" for k, v in profiles.items())
    )
    print(write_results("train_speed", "DiscreteSAC training speed on CPU", rows, columns, notes))


if __name__ == "__main__":
    main()
