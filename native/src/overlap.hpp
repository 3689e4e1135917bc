// dbfc::PhysicsOverlap: a physics step's first half and its DBFC step at the same time, on two
// threads.
//
// MuJoCo's mj_step is mj_step1 (positions and velocities: kinematics, collision, M and its factor,
// the bias forces; about half of a standing humanoid's step) then mj_step2 (actuation from
// MjData.ctrl, the constraint solve, integration), bit for bit (the Euler and implicit integrators;
// not RK4). mj_step1 reads qpos and qvel, which it does not write, and not ctrl; a DBFC step that
// reads nothing else of MjData while it runs (closed_loop.cpp reads what a nominal needs before) can
// compute the torques meanwhile, which mj_step2 then applies: the same numbers as one after the
// other. The DBFC step runs on the helper thread (its
// model, matrices and solver stay in that core's cache) and MuJoCo on the calling thread (MjData
// stays in this one's): only qpos, qvel and the torques cross between them.
//
// The helper spins while a loop runs (a hand-over costs ~0.1 µs, a wake-up from sleep several µs)
// and sleeps once it has had no work for a while; a job it has not picked up when the caller comes
// to wait for it runs on the caller (never worse than one thread by more than the hand-over).
#pragma once

namespace dbfc {

class PhysicsOverlap {
 public:
  using Job = void (*)(void* context);

  PhysicsOverlap() = default;  // the helper thread starts at the first begin()
  ~PhysicsOverlap();
  PhysicsOverlap(const PhysicsOverlap&) = delete;
  PhysicsOverlap& operator=(const PhysicsOverlap&) = delete;

  // job(context) on the helper thread, from now (at most one begun and not joined).
  void begin(Job job, void* context);
  // Returns once that job has run (here, if the helper had not started it); rethrows what it threw.
  void join();

 private:
  struct Helper;  // the thread, the hand-over state, the sleep
  Helper& helper();

  Helper* helper_ = nullptr;
  // The fork the helper was started after: a child process has no copy of its parent's threads, so
  // an object copied into one (e.g. an env of a vector env's parent, collected in a worker) starts a
  // helper of its own there and never touches the parent's (whose mutex may be held forever).
  unsigned generation_ = 0;
};

}  // namespace dbfc
