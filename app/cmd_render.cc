// rcvs render: the flags of one camera image (the stage logic: pipeline::RenderImage).
#include "app/common.h"
#include "pipeline/pipeline.h"

namespace rcvs::app {

void RegisterRenderCommand(CLI::App& app, int* exit_code) {
  static CommonOptions opt_storage;  // flag storage: lives as long as the process
  auto* opt = &opt_storage;
  static pipeline::RenderImageRequest flags_storage;
  auto* flags = &flags_storage;
  auto* cmd = app.add_subcommand("render", "Render one camera image at time t on the nominal trajectory (PNG)");
  AddCommonFlags(cmd, opt);
  cmd->add_option("--t", flags->t, "Time on the nominal trajectory [s]")->required();
  cmd->add_option("--out-png", flags->out_png, "PNG file to write (default: <out>/render.png)");
  cmd->add_option("--spp", flags->spp, "Samples per pixel (a square: 1, 4, 9, 16, ...; default render.samples_per_pixel)");
  cmd->add_option("--sun", flags->sun_N, "Sun direction in N (three numbers; default: render.sun_direction_N)")
      ->expected(3);
  cmd->add_flag("--no-noise", flags->no_noise, "Noiseless sensor (mean signal only)");
  cmd->callback([opt, flags, exit_code] { *exit_code = pipeline::RenderImage(MakeContext(*opt), *flags); });
}

}  // namespace rcvs::app
