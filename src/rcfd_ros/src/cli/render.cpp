// rcfd render: a film (.mp4) or a strip of frames (.png) of a policy in the MuJoCo robot, rendered
// headless with MuJoCo's renderer on an OSMesa context (no display, no GPU) and encoded by ffmpeg.
// The episode is `rcfd eval --episodes 1` with the same seed and live corruption: the same states,
// the same return. On an RCFD model, the bodies whose joints carry a flagged channel are drawn red
// and the overlay names the flagged channels.
#include <GL/osmesa.h>
#include <mujoco/mujoco.h>
#include <rcfd_core/data/bundle.h>
#include <rcfd_core/env/eval.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include "common.h"
#include "model_run.h"

namespace rcfd_cli {
namespace {

struct RenderArgs {
  EvalArgs eval;  // model, seed, live corruption, repair, max_repaired
  std::string env, out;
  int width = 0, height = 0;  // 0: 640x480 for a film, 320x320 per frame for a strip
  int frames = 6;             // strip: frames, evenly spaced over --steps
  int steps = 1000;           // control steps at most (the episode may end before)
  int every = 0;              // film: a frame every this many control steps (0: 1 for .mp4, 4 for .gif)
  bool json = false;
};

std::string replace_once(std::string s, const std::string& what, const std::string& with) {
  const auto at = s.find(what);
  if (at == std::string::npos) throw std::runtime_error("render: the MJCF has no '" + what + "'");
  return s.replace(at, what.size(), with);
}

// MuJoCo's renderer on an OSMesa context, over a copy of the robot's model with a sky, a checkered
// floor and an offscreen buffer of the frame's size (visual assets only: the states are the env's)
class Renderer {
 public:
  Renderer(const rcfd::MujocoEnv& env, int w, int h) : w_(w), h_(h) {
    std::string xml = env.mjcf();
    xml = replace_once(xml, "<worldbody>",
                       "<visual><global offwidth=\"" + std::to_string(w) + "\" offheight=\"" + std::to_string(h) +
                           "\"/><quality shadowsize=\"4096\"/><headlight ambient=\"0.35 0.35 0.35\"/></visual>"
                           "<asset><texture name=\"rcfd_sky\" type=\"skybox\" builtin=\"gradient\" rgb1=\"0.55 0.7 "
                           "0.85\" rgb2=\"0.1 0.12 0.18\" width=\"256\" height=\"256\"/>"
                           "<texture name=\"rcfd_floor\" type=\"2d\" builtin=\"checker\" rgb1=\"0.26 0.3 0.34\" "
                           "rgb2=\"0.18 0.21 0.24\" width=\"512\" height=\"512\"/>"
                           "<material name=\"rcfd_floor\" texture=\"rcfd_floor\" texrepeat=\"40 40\" "
                           "reflectance=\"0.04\"/></asset><worldbody>");
    xml = replace_once(xml, "<geom name=\"floor\"", "<geom name=\"floor\" material=\"rcfd_floor\"");
    m_ = rcfd::compile_mjcf(env.name() + "-render.xml", xml);
    if (m_->nq != env.model()->nq || m_->nbody != env.model()->nbody)
      throw std::runtime_error("render: the render model differs from the robot's");
    d_ = mj_makeData(m_);
    ctx_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
    if (!ctx_) throw std::runtime_error("render: OSMesa could not create a context (libosmesa6)");
    buffer_.resize(static_cast<size_t>(w) * static_cast<size_t>(h) * 4);
    if (!OSMesaMakeCurrent(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, w, h))
      throw std::runtime_error("render: OSMesa could not make its context current");
    mjv_defaultScene(&scn_);
    mjr_defaultContext(&con_);
    mjv_defaultOption(&opt_);
    mjv_defaultCamera(&cam_);
    mjv_makeScene(m_, &scn_, 2000);
    mjr_makeContext(m_, &con_, h >= 400 ? mjFONTSCALE_150 : mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
    if (con_.currentBuffer != mjFB_OFFSCREEN) throw std::runtime_error("render: no offscreen buffer");
    // a free camera aimed at the root body's x every frame (MuJoCo's tracking camera smooths, and
    // lags behind a strip's far-apart frames), at a fixed height below the root's initial one
    cam_.type = mjCAMERA_FREE;
    root_ = env.root_body();
    look_z_ = 0.7 * env.model()->body_pos[3 * root_ + 2];
    // the gym robots' framing; any other robot: from the size of its model
    cam_.distance = env.name() == "halfcheetah"          ? 4.0
                    : rcfd::is_builtin_robot(env.name()) ? 4.2
                                                         : std::max(1.0, 2.5 * env.model()->stat.extent);
    cam_.azimuth = 90;
    cam_.elevation = -8;
    base_rgba_.assign(m_->geom_rgba, m_->geom_rgba + 4 * m_->ngeom);
    for (int g = 0; g < m_->ngeom; ++g)
      if (m_->geom_bodyid[g] != 0) {  // the robot: a warm tone instead of MuJoCo's grey
        const float tone[4] = {0.82f, 0.64f, 0.45f, 1.0f};
        std::copy(tone, tone + 4, base_rgba_.begin() + 4 * g);
      }
  }
  ~Renderer() {
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
    if (d_) mj_deleteData(d_);
    if (m_) mj_deleteModel(m_);
    if (ctx_) OSMesaDestroyContext(ctx_);
  }
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// The env's current state, `red` bodies in red, overlay texts (on frames at least 240 wide); `rgb`: h rows of w RGB
  /// pixels, top first.
  void frame(const rcfd::MujocoEnv& env, const std::set<int>& red, const std::string& top_left,
             const std::string& top_right, const std::string& bottom_left, std::vector<uint8_t>& rgb) {
    const rcfd::VecD qpos = env.qpos(), qvel = env.qvel();  // copies: one vector each
    std::copy(qpos.data(), qpos.data() + m_->nq, d_->qpos);
    std::copy(qvel.data(), qvel.data() + m_->nv, d_->qvel);
    mj_forward(m_, d_);
    cam_.lookat[0] = d_->xpos[3 * root_];  // the root body (the spec's root_body)
    cam_.lookat[1] = 0;
    cam_.lookat[2] = look_z_;
    std::copy(base_rgba_.begin(), base_rgba_.end(), m_->geom_rgba);
    for (int g = 0; g < m_->ngeom; ++g)
      if (red.count(m_->geom_bodyid[g])) {
        const float r[4] = {0.92f, 0.16f, 0.12f, 1.0f};
        std::copy(r, r + 4, m_->geom_rgba + 4 * g);
      }
    const mjrRect view{0, 0, w_, h_};
    mjv_updateScene(m_, d_, &opt_, nullptr, &cam_, mjCAT_ALL, &scn_);
    mjr_render(view, &scn_, &con_);
    const bool text = w_ >= 240;  // smaller frames would be covered by it
    if (text && !top_left.empty()) mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, view, top_left.c_str(), "", &con_);
    if (text && !top_right.empty()) mjr_overlay(mjFONT_NORMAL, mjGRID_TOPRIGHT, view, top_right.c_str(), "", &con_);
    if (text && !bottom_left.empty())
      mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, view, bottom_left.c_str(), "", &con_);
    std::vector<uint8_t> up(static_cast<size_t>(w_) * static_cast<size_t>(h_) * 3);
    mjr_readPixels(up.data(), nullptr, view, &con_);
    rgb.resize(up.size());
    const size_t row = static_cast<size_t>(w_) * 3;
    for (int y = 0; y < h_; ++y)  // OpenGL's rows run bottom up
      std::memcpy(rgb.data() + static_cast<size_t>(y) * row, up.data() + static_cast<size_t>(h_ - 1 - y) * row, row);
  }

 private:
  int w_, h_;
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  OSMesaContext ctx_ = nullptr;
  std::vector<unsigned char> buffer_;
  mjvScene scn_;
  mjrContext con_;
  mjvOption opt_;
  mjvCamera cam_;
  std::vector<float> base_rgba_;
  int root_ = 1;
  double look_z_ = 0.8;
};

// ffmpeg reading raw RGB frames on its standard input, writing `out` (a temporary name, renamed
// by the caller)
class Encoder {
 public:
  enum class Format { kMp4, kGif, kPng };
  Encoder(const std::string& out, Format f, int w, int h, double fps) {
    if (run_capture("command -v ffmpeg").second != 0)
      throw UserError("--out " + out + ": ffmpeg not found (Debian: apt-get install ffmpeg)");
    std::ostringstream cmd;
    cmd << "ffmpeg -loglevel error -y -f rawvideo -pix_fmt rgb24 -s " << w << "x" << h << " -r " << fps << " -i - ";
    if (f == Format::kMp4)
      cmd << "-c:v libx264 -pix_fmt yuv420p -crf 23 -movflags +faststart -f mp4 ";
    else if (f == Format::kGif)  // one palette for the whole film
      cmd << "-vf 'split[a][b];[a]palettegen=max_colors=128[p];[b][p]paletteuse' -loop 0 -f gif ";
    else
      cmd << "-frames:v 1 -c:v png -f image2 ";
    cmd << "'" << out << "'";
    pipe_ = ::popen(cmd.str().c_str(), "w");
    if (!pipe_) throw std::runtime_error("render: could not start ffmpeg");
  }
  void write(const std::vector<uint8_t>& rgb) {
    if (std::fwrite(rgb.data(), 1, rgb.size(), pipe_) != rgb.size())
      throw std::runtime_error("render: ffmpeg stopped reading frames");
  }
  void finish() {
    const int status = ::pclose(pipe_);
    pipe_ = nullptr;
    if (status != 0) throw std::runtime_error("render: ffmpeg failed (exit status " + std::to_string(status) + ")");
  }
  ~Encoder() {
    if (pipe_) ::pclose(pipe_);
  }

 private:
  FILE* pipe_ = nullptr;
};

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

int run_render(RenderArgs a) {
  const bool gif = ends_with(a.out, ".gif"), film = gif || ends_with(a.out, ".mp4");
  if (!film && !ends_with(a.out, ".png"))
    throw UserError("--out " + a.out + ": expected a .mp4 or .gif film or a .png strip");
  if (a.every < 0) throw UserError("--every must be positive");
  if (a.every == 0) a.every = gif ? 4 : 1;
  require_out_dir(a.out);
  if (a.eval.model.empty()) throw UserError("--model is required");
  if (!fs::exists(a.eval.model)) throw UserError("--model " + a.eval.model + ": no such file");
  if (a.eval.obs_noise < 0 || a.eval.obs_noise > 1) throw UserError("--obs-noise must be in [0, 1]");
  if (a.steps <= 0) throw UserError("--steps must be positive");
  if (!film && a.frames <= 0) throw UserError("--frames must be positive");
  if (a.width == 0) a.width = film ? 640 : 320;
  if (a.height == 0) a.height = film ? 480 : 320;
  if (a.width < 16 || a.height < 16 || a.width > 4096 || a.height > 4096 || a.width % 2 || a.height % 2)
    throw UserError("--width/--height: even sizes from 16 to 4096 pixels expected");
  rcfd::MujocoEnv env(a.env);
  ModelRun run(a.eval, env);
  const rcfd::RuntimeOutput* diag = run.policy().diagnosis();
  // the body each observation channel's joint moves
  std::vector<int> body_of;
  for (const auto& n : run.policy().meta().obs_names) {
    const int j = mj_name2id(env.model(), mjOBJ_JOINT, n.substr(0, n.rfind('/')).c_str());
    body_of.push_back(j < 0 ? -1 : env.model()->jnt_bodyid[j]);
  }
  Renderer renderer(env, a.width, a.height);
  const double fps = 1.0 / (env.dt() * a.every);  // real time
  const std::string tmp = a.out + ".tmp";
  const int strip_every = std::max(1, a.steps / a.frames);
  std::vector<std::vector<uint8_t>> strip;
  std::unique_ptr<Encoder> enc;
  if (film)
    enc = std::make_unique<Encoder>(tmp, gif ? Encoder::Format::kGif : Encoder::Format::kMp4, a.width, a.height, fps);
  std::string title = run.policy().meta().algo + (diag ? (a.eval.no_repair ? ", repair off" : ", repair on") : "");
  if (a.eval.obs_noise > 0) {
    char b[96];
    std::snprintf(b, sizeof b, "\nrandom attack: %.0f %% of steps, eps %.2g", 100 * a.eval.obs_noise,
                  a.eval.obs_noise_scale);
    title += b;
  }
  int step = 0, film_frames = 0;
  size_t flagged_steps = 0, corrupted_steps = 0;
  std::vector<uint8_t> rgb;
  rcfd::PolicyFn policy = [&](const rcfd::VecD& x, rcfd::VecD& y) {
    run.act(x, y);
    corrupted_steps += run.last_hit();
    const bool strip_frame = !film && step % strip_every == 0 && strip.size() < static_cast<size_t>(a.frames);
    const bool film_frame = film && step % a.every == 0;
    if (step < a.steps && (film_frame || strip_frame)) {
      std::set<int> red;
      std::string flags;
      if (diag && diag->flagged > 0) {
        // one channel per line, a count past three (MuJoCo's overlay lines are short buffers)
        for (size_t c = 0; c < diag->flags.size(); ++c)
          if (diag->flags[c]) {
            if (body_of[c] > 0) red.insert(body_of[c]);
            if (diag->flagged <= 3) flags += "\nflagged " + run.policy().meta().obs_names[c].substr(0, 40);
          }
        if (diag->flagged > 3) flags = "\n" + std::to_string(diag->flagged) + " channels flagged";
        flags = flags.substr(1);
      }
      if (run.last_hit()) flags = "observation corrupted" + std::string(flags.empty() ? "" : "\n") + flags;
      char right[64];
      std::snprintf(right, sizeof right, "t %.2f s\nx %.2f m", step * env.dt(), env.qpos()(0));
      renderer.frame(env, red, film ? title : "", right, flags, rgb);
      if (film) {
        enc->write(rgb);
        ++film_frames;
      } else {
        strip.push_back(rgb);
      }
    }
    flagged_steps += diag && diag->flagged > 0;
    ++step;
  };
  // one episode, as `rcfd eval --episodes 1`; frames stop at --steps
  const rcfd::EvalResult r =
      rcfd::evaluate(env, policy, 1, a.eval.seed, {}, [&](double reward) { run.reward(reward); });
  const int shown = std::min(step, a.steps);
  if (film) {
    enc->finish();
  } else {
    // the strip: the frames side by side, a 4-pixel gap between them
    const int gap = 4, n = static_cast<int>(strip.size());
    const int sw = n * a.width + (n - 1) * gap + (n * a.width + (n - 1) * gap) % 2;
    std::vector<uint8_t> out(static_cast<size_t>(sw) * static_cast<size_t>(a.height) * 3, 255);
    for (int k = 0; k < n; ++k)
      for (int y = 0; y < a.height; ++y)
        std::memcpy(out.data() + (static_cast<size_t>(y) * sw + static_cast<size_t>(k) * (a.width + gap)) * 3,
                    strip[static_cast<size_t>(k)].data() + static_cast<size_t>(y) * a.width * 3,
                    static_cast<size_t>(a.width) * 3);
    Encoder e(tmp, Encoder::Format::kPng, sw, a.height, 1);
    e.write(out);
    e.finish();
  }
  fs::rename(tmp, a.out);
  const int frames = film ? film_frames : static_cast<int>(strip.size());
  std::printf(
      "%s: %d frames of %dx%d, %d steps shown (episode of %d, return %.2f, normalised %.2f); %zu steps corrupted, "
      "%zu flagged\n",
      a.out.c_str(), frames, a.width, a.height, shown, r.episodes[0].length, r.episodes[0].ret,
      env.normalized_score(r.episodes[0].ret), corrupted_steps, flagged_steps);
  if (a.json)
    std::cout << json{{"out", a.out},
                      {"frames", frames},
                      {"width", a.width},
                      {"height", a.height},
                      {"steps_shown", shown},
                      {"episode_length", r.episodes[0].length},
                      {"return", r.episodes[0].ret},
                      {"normalized", env.normalized_score(r.episodes[0].ret)},
                      {"corrupted_steps", corrupted_steps},
                      {"flagged_steps", flagged_steps}}
                     .dump()
              << std::endl;
  return 0;
}

}  // namespace

void add_render(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<RenderArgs>();
  auto* cmd = app.add_subcommand("render", "film (.mp4) or strip (.png) of a policy in the MuJoCo robot, headless");
  cmd->add_option("--model", a->eval.model, "model bundle (.rcfd)")->required();
  cmd->add_option("--env", a->env,
                  "a built-in robot (hopper, walker2d, halfcheetah) or a robot spec file (docs/robot_spec.md)")
      ->required();
  cmd->add_option("--out", a->out, "film.mp4 or film.gif (real time) or strip.png")->required();
  cmd->add_option("--every", a->every, "films: a frame every this many control steps (default 1 for .mp4, 4 for .gif)");
  cmd->add_option("--seed", a->eval.seed, "episode seed, as rcfd eval --seed")->capture_default_str();
  cmd->add_option("--obs-noise", a->eval.obs_noise, "live random observation corruption: probability per step")
      ->capture_default_str();
  cmd->add_option("--obs-noise-scale", a->eval.obs_noise_scale, "its epsilon, in units of the model's obs std")
      ->capture_default_str();
  cmd->add_flag("--no-repair", a->eval.no_repair, "RCFD models: diagnose but act on the received observation");
  cmd->add_option("--max-repaired", a->eval.max_repaired, "RCFD models: as rcfd eval --max-repaired")
      ->capture_default_str();
  cmd->add_option("--steps", a->steps, "control steps shown at most")->capture_default_str();
  cmd->add_option("--frames", a->frames, "strip: frames, evenly spaced over --steps")->capture_default_str();
  cmd->add_option("--width", a->width, "frame width (default 640 for a film, 320 for a strip)");
  cmd->add_option("--height", a->height, "frame height (default 480 for a film, 320 for a strip)");
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_render(*a); }});
}

}  // namespace rcfd_cli
