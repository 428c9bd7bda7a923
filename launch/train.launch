<launch>
  <!-- Offline training from a transition bag with a config (runs `rcfd train`; the launch ends
       with it). The bundle serves with serve.launch / demo.launch.
         roslaunch launch/train.launch bag:=data.bag out:=policy.rcfd algo:=rcfd -->
  <arg name="bag" doc="transition bag (rcfd collect / rcfd corrupt / transition_recorder)"/>
  <arg name="out" doc="model bundle (.rcfd) to write"/>
  <arg name="algo" default="rcfd" doc="bc, iql, riql, cql, edac, rcfd, dt or rdt"/>
  <arg name="robot" default="hopper" doc="selects config/ROBOT.yaml when config is not given"/>
  <arg name="config" default="$(dirname)/../config/$(arg robot).yaml" doc="training config (YAML)"/>
  <arg name="steps" default="20000" doc="gradient steps"/>
  <arg name="seed" default="0" doc="seed of the run"/>
  <arg name="run_dir" default="" doc="run folder (progress CSV, checkpoints); empty: runs/NAME of out"/>
  <node pkg="rcfd_ros" type="rcfd" name="train" output="screen" required="true"
        args="$(eval 'train --algo ' + algo + ' --bag ' + bag + ' --config ' + config + ' --steps ' + str(steps) + ' --seed ' + str(seed) + ' --out ' + out + ((' --run-dir ' + run_dir) if run_dir else ''))"/>
</launch>
