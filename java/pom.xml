<?xml version="1.0" encoding="UTF-8"?>
<!-- The Java side of jointppo: the Agent API over the native library (crates/jointppo-jni),
     the Gym-microRTS environment, a training main, an evaluation main and JointPPOBot.
     `mvn install` puts into the local Maven repository jointppo:jointppo (the classes) and
     jointppo:jointppo:natives-linux-x86_64 (libjointppo_jni.so and the libtorch libraries it
     needs, as resources that jointppo.NativeLibrary extracts at first load; made by
     `scripts/package natives`, which builds them with cargo). -DskipNatives leaves the natives
     jar out (java/run and quick packaging). The tests load the library of the cargo build.
     microRTS's jars (engine, CoacAI, the competition bots) are in no public Maven repository:
     scripts/setup installs them into the local one as org.microrts:NAME:gym-microrts-0.3.2.
     microrts first, because Coac.jar and the bots' jars bundle older engine classes. -->
<project xmlns="http://maven.apache.org/POM/4.0.0"
         xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
         xsi:schemaLocation="http://maven.apache.org/POM/4.0.0 http://maven.apache.org/xsd/maven-4.0.0.xsd">
  <modelVersion>4.0.0</modelVersion>
  <groupId>jointppo</groupId>
  <artifactId>jointppo</artifactId>
  <version>0.1.0</version>
  <name>jointppo Java API and microRTS bots</name>

  <properties>
    <maven.compiler.release>17</maven.compiler.release>
    <project.build.sourceEncoding>UTF-8</project.build.sourceEncoding>
    <repo.root>${project.basedir}/..</repo.root>
    <microrts.home>${repo.root}/.deps/microrts</microrts.home>
    <microrts.version>gym-microrts-0.3.2</microrts.version>
    <!-- Where the tests load the native library from; cargo build -release puts it here. -->
    <jointppo.library.path>${repo.root}/target/release/libjointppo_jni.so</jointppo.library.path>
  </properties>

  <dependencyManagement>
    <dependencies>
      <dependency>
        <groupId>org.junit</groupId>
        <artifactId>junit-bom</artifactId>
        <version>5.14.5</version>
        <type>pom</type>
        <scope>import</scope>
      </dependency>
    </dependencies>
  </dependencyManagement>

  <dependencies>
    <!-- Before microrts.jar, which bundles old copies of gson and JUnit 5: the class path's
         first copy of a class wins. -->
    <dependency>
      <groupId>com.google.code.gson</groupId>
      <artifactId>gson</artifactId>
      <version>2.13.2</version>
    </dependency>
    <dependency>
      <groupId>org.junit.jupiter</groupId>
      <artifactId>junit-jupiter</artifactId>
      <scope>test</scope>
    </dependency>
    <dependency>
      <groupId>org.junit.platform</groupId>
      <artifactId>junit-platform-launcher</artifactId>
      <scope>test</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>microrts</artifactId>
      <version>${microrts.version}</version>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>coac</artifactId>
      <version>${microrts.version}</version>
    </dependency>
    <!-- The other competition bots of the gym-microrts 0.3.2 sdist, built by class name (Opponent):
         needed when running only. -->
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>droplet</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>grojoa3n</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>izanagi</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>mixedbot</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>rojobot</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>tiamatbot</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>umsbot</artifactId>
      <version>${microrts.version}</version>
      <scope>runtime</scope>
    </dependency>
  </dependencies>

  <build>
    <resources>
      <!-- The paper's microRTS preset, shared with the CLI. -->
      <resource>
        <directory>${repo.root}/configs</directory>
        <includes><include>paper-microrts.toml</include></includes>
      </resource>
    </resources>
    <plugins>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-resources-plugin</artifactId>
        <version>3.3.1</version>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-compiler-plugin</artifactId>
        <version>3.13.0</version>
        <configuration>
          <compilerArgs><arg>-Xlint:all,-serial,-options</arg></compilerArgs>
        </configuration>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-surefire-plugin</artifactId>
        <version>3.5.4</version>
        <configuration>
          <systemPropertyVariables>
            <jointppo.library.path>${jointppo.library.path}</jointppo.library.path>
            <jointppo.policy.library.path>${repo.root}/target/release/libjointppo_policy_jni.so</jointppo.policy.library.path>
            <jointppo.microrts.home>${microrts.home}</jointppo.microrts.home>
            <jointppo.models>${repo.root}/models</jointppo.models>
            <java.awt.headless>true</java.awt.headless>
          </systemPropertyVariables>
          <!-- libtorch's OpenMP and the JVM share the cores: without these, training slows ~10x. -->
          <environmentVariables>
            <OMP_NUM_THREADS>1</OMP_NUM_THREADS>
            <OMP_WAIT_POLICY>PASSIVE</OMP_WAIT_POLICY>
          </environmentVariables>
          <argLine>-Xmx2g</argLine>
        </configuration>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-jar-plugin</artifactId>
        <version>3.4.2</version>
      </plugin>
      <plugin>
        <!-- Writes target/classpath.txt for java/run (the mains outside Maven). -->
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-dependency-plugin</artifactId>
        <version>3.8.1</version>
        <executions>
          <execution>
            <id>classpath</id>
            <phase>generate-resources</phase>
            <goals><goal>build-classpath</goal></goals>
            <configuration>
              <outputFile>${project.build.directory}/classpath.txt</outputFile>
              <includeScope>runtime</includeScope>
            </configuration>
          </execution>
        </executions>
      </plugin>
    </plugins>
  </build>

  <profiles>
    <!-- The natives jar (jointppo-VERSION-natives-linux-x86_64.jar): on unless -DskipNatives. -->
    <profile>
      <id>natives</id>
      <activation>
        <property><name>!skipNatives</name></property>
      </activation>
      <build>
        <plugins>
          <plugin>
            <groupId>org.codehaus.mojo</groupId>
            <artifactId>exec-maven-plugin</artifactId>
            <version>3.5.0</version>
            <executions>
              <execution>
                <id>natives</id>
                <phase>prepare-package</phase>
                <goals><goal>exec</goal></goals>
                <configuration>
                  <executable>bash</executable>
                  <arguments>
                    <argument>${repo.root}/scripts/package</argument>
                    <argument>natives</argument>
                  </arguments>
                </configuration>
              </execution>
            </executions>
          </plugin>
          <plugin>
            <groupId>org.apache.maven.plugins</groupId>
            <artifactId>maven-jar-plugin</artifactId>
            <executions>
              <execution>
                <id>natives</id>
                <phase>package</phase>
                <goals><goal>jar</goal></goals>
                <configuration>
                  <classifier>natives-linux-x86_64</classifier>
                  <classesDirectory>${project.build.directory}/natives</classesDirectory>
                </configuration>
              </execution>
            </executions>
          </plugin>
        </plugins>
      </build>
    </profile>
  </profiles>
</project>
