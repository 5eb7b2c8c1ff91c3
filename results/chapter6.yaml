# Chapter 6 of the dissertation as tables: what `python -m drake_manip.rl.chapter6_tables` reads to
# regenerate the "Chapter 6 tables" section of docs/results.md (and docs/figures/).
# Per row: `files` (results of training/evaluate_romannet.py, paths from the repository root; several
# are pooled), `expect` (header fields each file must hold, checked), `dissertation` (its figure, as
# text, printed beside ours). A row whose files do not exist yet prints "not run".
# Dissertation figures: Kumra 2022, tables 6.1-6.4, and the peers it compares with (VPG, SPOT).
tables:
  - id: "Table 6.1"
    title: Dense clutter removal (completion, pick success, action efficiency)
    kind: tasks
    dissertation_heading: dissertation (completion / pick success / efficiency, %)
    note: >
      Target: completion 100 %, pick success >= 96 %, action efficiency >= 95 %. The dissertation's
      test is 30 adversarial objects (trained on 10); the toy-block rows are ours beside it.
      Peers on that test: VPG 100 / 67.7 / 60.9 %, SPOT 100 / 84 / 74 %.
    rows:
      - label: RoManNet, 30 adversarial objects
        files: []
        dissertation: 100 / 96.2 / 94.6
      - label: PAC-RoManNet, 30 adversarial objects
        files: []
      - label: RoManNet (shipped clutter weights), 30 toy blocks
        files: [results/romannet_clutter/test_30_blocks.json]
        expect: {task: clutter, num_objects: 30}
        dissertation: 100 / 96.2 / 94.6 (adversarial)
      - label: the same, on the faster RL step (7881e72)
        files: [results/romannet_clutter/test_30_blocks_7881e72.json]
        expect: {task: clutter, num_objects: 30}
      - label: RoManNet (shipped clutter weights), 10 toy blocks
        files: [results/romannet_clutter/test_10_blocks.json]
        expect: {task: clutter, num_objects: 10}

  - id: "Table 6.2"
    title: The 11 challenging arrangements
    kind: arrangements
    dissertation_heading: dissertation (cases fully completed / completion / efficiency)
    note: >
      Target: all 11 cases at 100 % completion (the dissertation: 10 of 11), action efficiency >= 90 %.
      The dissertation gives the figures over all cases only. Ours: `python training/evaluate_romannet.py
      --weights drake_manip/models/pretrained/romannet_clutter.safetensors --task arrangements --runs 30
      --seed 0` (code of d44575e, resumed across stops): 11 of 11 cases at 100 % completion, action
      efficiency 95.9-112.2 % per case; met.
    rows:
      - label: RoManNet (shipped clutter weights), 30 runs per case
        files: [results/romannet_arrangements/test_30runs.json]
        expect: {task: arrangements}
        dissertation: 10 of 11 / 98.8 % / 89.4 %

  - id: "Table 6.3"
    title: Block stacking, goal heights 2 to 5
    kind: tasks
    dissertation_heading: dissertation (action efficiency, %)
    note: >
      30 runs per height from 10 cubes. "net's angle": picks take the network's own angle
      (--no-align-picks, as trained); "align_picks": picks turn square to the cube's faces seen in depth.
      Peer: SPOT 74 / 61 / 48 / 35 % at heights 2 / 3 / 4 / 5.
    rows:
      - label: height 2, net's angle
        files: [results/romannet_stacking/h2_net_angle.json]
        expect: {task: stacking, goal_height: 2, align_picks: false}
        dissertation: "99"
      - label: height 2, align_picks
        files: [results/romannet_stacking/h2_align.json]
        expect: {task: stacking, goal_height: 2, align_picks: true}
      - label: height 3, net's angle
        files: [results/romannet_stacking/h3_net_angle.json]
        expect: {task: stacking, goal_height: 3, align_picks: false}
        dissertation: "96"
      - label: height 3, align_picks
        files: [results/romannet_stacking/h3_align.json]
        expect: {task: stacking, goal_height: 3, align_picks: true}
      - label: height 4, net's angle
        files: [results/romannet_stacking/h4_net_angle.json]
        expect: {task: stacking, goal_height: 4, align_picks: false}
        dissertation: "94"
      - label: height 4, align_picks (--seed 0)
        files: [results/romannet_stacking/test_seed0.json]
        expect: {task: stacking, goal_height: 4, align_picks: true, seed: 0}
      - label: the same, on the faster RL step (7881e72)
        files: [results/romannet_stacking/h4_align_7881e72.json]
        expect: {task: stacking, goal_height: 4, align_picks: true, seed: 0}
      - label: height 5, net's angle
        files: [results/romannet_stacking/h5_net_angle.json]
        expect: {task: stacking, goal_height: 5, align_picks: false}
        dissertation: "91"
      - label: height 5, align_picks
        files: [results/romannet_stacking/h5_align.json]
        expect: {task: stacking, goal_height: 5, align_picks: true}

  - id: "Table 6.4"
    title: Mixed-item bin picking with suction
    kind: tasks
    dissertation_heading: dissertation (pick success, real robot)
    note: >
      PAC-RoManNet trained 2,000 iterations on the UR10 two-bin cell. Target: pick success >= 96 %.
      The cell's ceiling, a policy that sees the ground truth (`python tools/suction_oracle.py
      --episodes 3 --out results/romannet_suction/suction_oracle_3episodes.json`, 10 household items,
      2 transfers): since 5711e0c 56 of 56 picks (100 %) and 51 of 56 places (91 %), 3 of 3 episodes done. Before, 29 of 62 picks and 19 of 29 places, and every
      episode stalled after its first transfer: solved from the parked pose, IK put the destination
      bin's pre-poses on a branch reaching back over the shoulder and the free move there ended
      blocked (joint 2); the cell now seeds its keyframes over the cell, elbow up. Picks along the
      surface normal of tilted faces (the cup seals within 25°) count too: with the seed but straight
      down, 55 of 60 picks (91.7 %) and 49 of 55 places. A first PAC-RoManNet run on 30 items
      (`train_romannet.py --task suction --network pac --num-objects 30 --seed 0`), on the cell before these fixes, was stopped at
      iteration 800 at 25-31 % pick success per 100 iterations, no episode completed.
      On the fixed cell (5711e0c), PAC-RoManNet trained 2,000 iterations on 30 items
      (`train_romannet.py --task suction --network pac --num-objects 30 --seed 0 --iterations 2000`;
      58 minutes; pick success 34.8 % over its first 500 iterations, 60.8 % over its last 500; 1 of
      30 training episodes completed) and tested greedily, 30 runs of 10 items and 2 transfers
      (`evaluate_romannet.py --weights drake_manip/models/pretrained/romannet_suction_pac.safetensors
      --task suction --runs 30 --seed S`): pick success over all runs' picks 46.8 % (310 of 662) on the training
      items and 51.9 % (362 of 697) on held-out ones, against the target's 96 %: missed. The same
      weights on the cell of a8a5e80, whose candidates stay inside the bins (picks off the walls'
      rims, places 4 cm clear of the walls) and whose tilted picks tilt only as far as the seal
      cone needs, tested with `--avoid-repeated-failures` (a failed action on an unchanged
      heightmap is not tried again): 19 of 30 held-out runs completed (5 before), places 75.4 % (355
      of 471; 50.6 % before), picks 52.1 % over all runs' picks (471 of 904); on the training items
      23 of 30 (0 before), places 87.4 % (457 of 523; 71.4 %), picks 54.5 % (523 of 960; 46.8 %):
      the places were the cell's, the picks are the policy's. The ground-truth policy on that cell picks 54 of 54
      (`results/romannet_suction/suction_oracle_3episodes_a8a5e80.json`), so what is left is the
      learned pick; the weights were trained on the cell before. Retrained the same way, 2,000
      iterations on the cell of a8a5e80 (code of 64a39ff, 100 minutes; pick success 56.8 % over
      its first 500 iterations and 95.0 % over its last 500, 13 of 17 training episodes
      completed), and shipped as `romannet_suction_pac` (df3bd28), the net completes all 30
      held-out runs with 95.7 % pick success (534 of 558; places 383 of 535, 71.6 %) and all 30 runs on the training items
      with 96.2 % (579 of 602; places 507 of 579, 87.6 %): the target is met on the training
      items and missed by 0.3 points on the held-out ones (the dissertation's 93 % there is
      beaten). Held-out runs took fewer actions than the ideal 40 (action efficiency 107 %) because
      items were lost: both retrained run files were written again on 5bf3fd4, which counts the objects
      left outside both bins (the same 30 seeds, `--workers 1`; every run repeated the kept one action
      for action), and 123 of the 300 held-out items, 4.1 per run (0-7), ended outside both bins (on
      the training items 61 of 300, 2.0 per run),
      which the transfers then leave out, so "completed" there means both sources emptied, not every
      item moved. Where they go (one-off probe of held-out run 0, 5 lost): one fell onto the table
      between the bins 0.4 m from its place, so it dropped off the cup on the carry; three went over
      a wall after places 4-6 cm from it (the place region keeps 4 cm clear); one was left perched on
      the pile above the rim and later fell out. (Failed places: 2.4 per run on the training items, 5.1 on the held-out ones.) The column below counts the completed runs' picks only, the
      dissertation's rule for clutter.
    rows:
      - label: PAC-RoManNet (weights of 5f76b69, 2,000 iterations on the cell of 5711e0c), training items (--seed 0)
        files: [results/romannet_suction/test_training_items.json]
        expect: {task: suction, seed: 0}
        dissertation: 96 % (seen)
      - label: the same weights on the cell of a8a5e80 (candidates inside the bins, lesser tilts), repeats avoided, training items (--seed 0)
        files: [results/romannet_suction/test_training_items_a8a5e80_avoid_repeats.json]
        expect: {task: suction, seed: 0, avoid_repeated_failures: true}
        dissertation: 96 % (seen)
      - label: PAC-RoManNet (the same weights of 5f76b69), held-out items (--seed 1)
        files: [results/romannet_suction/test_heldout_items.json]
        expect: {task: suction, seed: 1}
        dissertation: 93 % (unseen)
      - label: the same weights on the cell of a8a5e80 (candidates inside the bins, lesser tilts), repeats avoided, held-out items (--seed 1)
        files: [results/romannet_suction/test_heldout_items_a8a5e80_avoid_repeats.json]
        expect: {task: suction, seed: 1, avoid_repeated_failures: true}
        dissertation: 93 % (unseen)
      - label: PAC-RoManNet retrained 2,000 iterations on the cell of a8a5e80 (`romannet_suction_pac`, df3bd28), repeats avoided, training items (--seed 0)
        files: [results/romannet_suction/test_training_items_retrained_avoid_repeats.json]
        expect: {task: suction, seed: 0, avoid_repeated_failures: true}
        dissertation: 96 % (seen)
      - label: the same retrained weights, repeats avoided, held-out items (--seed 1)
        files: [results/romannet_suction/test_heldout_items_retrained_avoid_repeats.json]
        expect: {task: suction, seed: 1, avoid_repeated_failures: true}
        dissertation: 93 % (unseen)

  - id: "Figure 6.11a"
    title: Network size and Q-map compute time against VPG and SPOT
    kind: architectures
    file: benchmarks/results/romannet_architectures.json
    plot: chapter6_architectures.png
    note: >
      `python benchmarks/romannet_architectures.py`: one Q-map computation (all primitives, all
      rotations) for one 224×224 observation, batch 1, CPU; untrained networks
      (drake_manip/models/baselines_vpg_spot.py). Ratios against RoManNet in the same run. The kept
      run shared 2 cores with other jobs (load average in the last row): at 2 threads every network
      ran slower than at 1, so the 1-thread column is the one to read.

  - id: "Figure 6.11b"
    title: Ablations on block stacking (goal 4), learning curves
    kind: curves
    plot: chapter6_learning_curves.png
    note: >
      Each to 2,500 iterations with the same seed; the trainer's learning_curve.csv (rolling mean
      action success and action efficiency over 50 iterations), kept under results/ablations/ with
      the run's card (command, SHA-256 of the final weights) and its greedy test. Every run:
      `python training/train_romannet.py --task stacking --goal-height 4 --iterations 2500 --out
      runs/abl_NAME --checkpoint-every 25 --keep-every 250 --resume --threads 1 --seed 0 --angle-head
      bins --no-align-picks --no-overlap --reward R --exploration E --network N` (acting and learning in
      turn, one thread: each run takes one core and replays from its seed; 2026-12-24, two runs at a
      time; TPG + LAE, TP + LAE and the base reward on the code of 949dbc9, 63-67 minutes each; TPG +
      epsilon-greedy and PAC-RoManNet stopped at checkpoints 825 and 800 and resumed on a73e15c and
      after, which change no stacking code, with a third job on the cores). The base reward (R = X) never stacks past 2: it is paid
      for taking the top cube off a 2-stack and for putting it back, and its greedy net does just that
      (run 0 of the test: 2-1-2-1... for all 30 actions), while TPG's progress term makes that pick a
      reversal.
    rows:
      - label: TPG + LAE
        file: results/ablations/tpg_lae/learning_curve.csv
      - label: TP + LAE
        file: results/ablations/tp_lae/learning_curve.csv
      - label: base reward + epsilon-greedy
        file: results/ablations/base_egreedy/learning_curve.csv
      - label: TPG + epsilon-greedy
        file: results/ablations/tpg_egreedy/learning_curve.csv
      - label: PAC-RoManNet (TPG + LAE)
        file: results/ablations/pac_tpg_lae/learning_curve.csv

  - id: "Figure 6.11b, greedy tests"
    title: The ablations' final networks, 30 greedy runs each (stacking, goal 4)
    kind: tasks
    note: >
      `python training/evaluate_romannet.py --weights runs/abl_NAME/romannet.safetensors --task stacking
      --goal-height 4 --runs 30 --seed 0 --no-align-picks --out results/ablations/NAME/test.json`: the
      final (iteration 2,500) weights, not chosen on these scenes, the net's own pick angle as trained.
      TPG + LAE completes 30 of 30 at 76.3 % action efficiency, below the shipped stacking weights'
      87.9 % on the same scenes (Table 6.3, trained 2,000 iterations with the overlap and a pick inset
      changed mid-run) and the dissertation's 94 %; 34 of its 133 places did not raise the stack. TP + LAE (the progress reward R = W·X·P, its label on the action pixel alone, without TPG's Gaussian spread) completes 28 of 30 at 73.8 %, with 95.4 % picks.
      TPG + epsilon-greedy completes 30 of 30 at 78.3 %, two points above TPG + LAE on these scenes
      (the dissertation has LAE ahead); its training curve sits lower (12 % rolling efficiency at the
      end, against 84 %): its schedule (VPG's, 0.5 · 0.9998^t) still explores 30 % of the actions at
      iteration 2,500, and the curve counts the exploring actions. PAC-RoManNet (TPG + LAE) completes
      29 of 30 at 76.8 %, level with RoManNet's 76.3 %, with 95.7 % picks. Each ablation is one
      seed, so differences of a few points between the TPG and TP runs are not established.
    rows:
      - label: TPG + LAE
        files: [results/ablations/tpg_lae/test.json]
        expect: {task: stacking, goal_height: 4}
      - label: TP + LAE
        files: [results/ablations/tp_lae/test.json]
        expect: {task: stacking, goal_height: 4}
      - label: base reward + epsilon-greedy
        files: [results/ablations/base_egreedy/test.json]
        expect: {task: stacking, goal_height: 4}
      - label: TPG + epsilon-greedy
        files: [results/ablations/tpg_egreedy/test.json]
        expect: {task: stacking, goal_height: 4}
      - label: PAC-RoManNet (TPG + LAE)
        files: [results/ablations/pac_tpg_lae/test.json]
        expect: {task: stacking, goal_height: 4}
